# Farm benchmarks; see README.md here. bench/compare.sh runs them at full size.
add_executable(tessera-bench-merge merge_bench.cpp)
target_link_libraries(tessera-bench-merge PRIVATE tessera_coordinator_core CLI11::CLI11
  nlohmann_json::nlohmann_json)

# A small run over gRPC, so that a coordinator change that makes the bench's job fail (it
# exits 1 unless the job ends done) shows here rather than in a long benchmark run.
add_test(NAME bench.merge_smoke
  COMMAND sh -c "rm -rf \"$1\" && exec \"$0\" --workers 8 --grpc --width 128 --height 128 --tile 32 --spp 16 --pass-spp 4 --border 0 --state \"$1\""
          $<TARGET_FILE:tessera-bench-merge> ${CMAKE_CURRENT_BINARY_DIR}/merge-smoke-state)
set_tests_properties(bench.merge_smoke PROPERTIES LABELS bench TIMEOUT 120)
