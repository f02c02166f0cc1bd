# Source hygiene (labels `format` and `tidy`): clang-format and clang-tidy with the
# repository's .clang-format and .clang-tidy (tools/format.sh, tools/tidy.sh). Skipped with
# the reason where the tools are not installed (scripts/setup.sh installs them).
#
# What each check covers: files and folders, "." for the whole tree; an empty list
# registers no test. Switching a check on: `tools/format.sh PATHS` (and fixing what
# `tools/tidy.sh PATHS` reports), then naming the PATHS here. The format check covers the
# folders that are clean today, the tidy check common/ and farm/ (clean today); the rest of
# the tree follows once no branch edits it.
set(TESSERA_FORMAT_CHECKED bench/embree bench/farm bench/render client/imageio fuzz
  tests/bad-scenes tests/integration tests/materials tests/memory tests/nori_tests
  tests/statistical worker render/include/tessera/render/bsdfs render/src/bsdfs
  render/include/tessera/render/core render/src/core render/include/tessera/render/emitters
  render/src/emitters render/include/tessera/render/filters render/src/filters)
set(TESSERA_TIDY_CHECKED common farm)

if(TESSERA_FORMAT_CHECKED)
  add_test(NAME format.clang_format.sources
    COMMAND ${PROJECT_SOURCE_DIR}/tools/format.sh --check ${TESSERA_FORMAT_CHECKED})
  set_tests_properties(format.clang_format.sources PROPERTIES LABELS format
    SKIP_RETURN_CODE 77)
endif()
if(TESSERA_TIDY_CHECKED)
  add_test(NAME tidy.clang_tidy.sources
    COMMAND ${PROJECT_SOURCE_DIR}/tools/tidy.sh -p ${PROJECT_BINARY_DIR} ${TESSERA_TIDY_CHECKED})
  set_tests_properties(tidy.clang_tidy.sources PROPERTIES LABELS tidy SKIP_RETURN_CODE 77
    TIMEOUT 3600)
endif()
