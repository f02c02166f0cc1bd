# Raw Embree ray rates against the rays the integrators trace (a benchmark; see
# embree_bench.cpp). The ctest runs only its --quick smoke mode (consistency checks, no time
# asserted), so that the benchmark keeps building and running.
add_executable(tessera-bench-embree embree_bench.cpp)
target_link_libraries(tessera-bench-embree PRIVATE tessera_renderer tessera_common CLI11::CLI11
  nlohmann_json::nlohmann_json)
add_test(NAME bench.embree_quick
  COMMAND tessera-bench-embree --quick --threads 2 --scene ${PROJECT_SOURCE_DIR}/scenes/cbox/cbox.xml)
set_tests_properties(bench.embree_quick PROPERTIES LABELS bench TIMEOUT 60)
