# Farm benchmarks (never run by ctest); see README.md here.
add_executable(tessera-bench-merge merge_bench.cpp)
target_link_libraries(tessera-bench-merge PRIVATE tessera_coordinator_core CLI11::CLI11
  nlohmann_json::nlohmann_json)
