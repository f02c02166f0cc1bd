# Source hygiene (labels `format` and `tidy`): clang-format and clang-tidy with the
# repository's .clang-format and .clang-tidy (tools/format.sh, tools/tidy.sh). Skipped with
# the reason where the tools are not installed (scripts/setup.sh installs them).
#
# What each check covers: files and folders, "." for the whole tree; an empty list
# registers no test. Switching a check on: `tools/format.sh PATHS` (and fixing what
# `tools/tidy.sh PATHS` reports), then naming the PATHS here. The format check covers the
# folders that are clean today, the tidy check common/ and farm/ (clean today); the rest of
# the tree follows once no branch edits it.
set(_renderer_checked bsdfs camera core emitters filters geometry nori_tests scene)
list(TRANSFORM _renderer_checked PREPEND render/include/tessera/render/ OUTPUT_VARIABLE _headers)
list(TRANSFORM _renderer_checked PREPEND render/src/ OUTPUT_VARIABLE _sources)
set(TESSERA_FORMAT_CHECKED bench/embree bench/farm bench/render client/imageio common farm fuzz
  ${_headers} ${_sources} tests/bad-scenes tests/convergence tests/dashboard tests/farm
  tests/integration tests/materials tests/memory tests/nori_tests tests/stability
  tests/statistical tests/unit worker)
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
