# CI smoke of the libFuzzer targets (label `fuzz`): fuzz/run.sh builds them with clang-14
# (ASan + UBSan) in a build tree of its own and runs each for a few seconds, replaying
# fuzz/regressions/ first; any crash fails the test. Long runs: `fuzz/run.sh 600`.
add_test(NAME fuzz.smoke COMMAND ${CMAKE_SOURCE_DIR}/fuzz/run.sh 5)
set_tests_properties(fuzz.smoke PROPERTIES LABELS fuzz TIMEOUT 1200
  ENVIRONMENT "TESSERA_FUZZ_BUILD=${CMAKE_BINARY_DIR}/fuzz-build;TESSERA_FUZZ_WORK=${CMAKE_CURRENT_BINARY_DIR}/work")
