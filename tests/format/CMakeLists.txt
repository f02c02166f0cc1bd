# Source hygiene (labels `format` and `tidy`): clang-format and clang-tidy with the
# repository's .clang-format and .clang-tidy (tools/format.sh, tools/tidy.sh), and the size
# and complexity of the product's functions (tools/function_size.sh, lizard). Skipped with
# the reason where the tools are not installed (scripts/setup.sh installs them).
#
# What each check covers: files and folders, "." for the whole tree; an empty list
# registers no test. The format check covers the whole tree, the tidy check common/ and
# farm/ (clean today); switching tidy on for more: fix what `tools/tidy.sh PATHS` reports,
# then name the PATHS here.
set(TESSERA_FORMAT_CHECKED .)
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
add_test(NAME format.function_size.product
  COMMAND ${PROJECT_SOURCE_DIR}/tools/function_size.sh)
set_tests_properties(format.function_size.product PROPERTIES LABELS format SKIP_RETURN_CODE 77)
