# The fuzz targets on every test run (label `fuzz`): the harnesses of fuzz/, built into the
# ordinary build with a replay driver (fuzz/replay_main.cpp), replay the seed corpus (every
# scene and mesh under scenes/ and tests/, tiles and JobSpecs from fuzz_seeds) and every fixed
# finding in fuzz/regressions/; a crash, an escaping exception other than tessera::Error, more
# than 10 s on one input or a single allocation above 2 GB fails the test. Fuzzing itself
# (libFuzzer, ASan + UBSan, a clang build of its own) is `fuzz/run.sh SECONDS`.
add_test(NAME fuzz.replay COMMAND ${CMAKE_SOURCE_DIR}/fuzz/run.sh --replay ${CMAKE_BINARY_DIR}/bin)
set_tests_properties(fuzz.replay PROPERTIES LABELS fuzz TIMEOUT 600
  ENVIRONMENT "TESSERA_FUZZ_WORK=${CMAKE_CURRENT_BINARY_DIR}/work")
