# The fleet benchmark: a real coordinator process and simulated workers (see bench/README.md).
add_executable(tessera-bench-fleet fleet_bench.cpp)
target_link_libraries(tessera-bench-fleet PRIVATE tessera_farm tessera_common CLI11::CLI11
  nlohmann_json::nlohmann_json)
add_dependencies(tessera-bench-fleet tessera-coordinator)
# A short run as a smoke test: every leased unit is merged or requeued and the JSON has its
# fields. No figure is checked (the machine's load decides them).
add_test(NAME bench.fleet_smoke
  COMMAND ${CMAKE_COMMAND} -DBENCH=$<TARGET_FILE:tessera-bench-fleet>
    -P ${CMAKE_CURRENT_SOURCE_DIR}/check_fleet.cmake)
set_tests_properties(bench.fleet_smoke PROPERTIES LABELS bench TIMEOUT 120)

# The soak: many small jobs through one coordinator; its RSS and state folder must stay flat
# once finished jobs reach the retention limit.
add_executable(tessera-bench-soak soak_bench.cpp)
target_link_libraries(tessera-bench-soak PRIVATE tessera_farm tessera_common CLI11::CLI11
  nlohmann_json::nlohmann_json)
add_dependencies(tessera-bench-soak tessera-coordinator)
add_test(NAME bench.soak_flat
  COMMAND ${CMAKE_COMMAND} -DBENCH=$<TARGET_FILE:tessera-bench-soak> -DRETAIN=30 -DEXPECT=flat
    -P ${CMAKE_CURRENT_SOURCE_DIR}/check_soak.cmake)
add_test(NAME bench.soak_unretained_grows
  COMMAND ${CMAKE_COMMAND} -DBENCH=$<TARGET_FILE:tessera-bench-soak> -DRETAIN=0 -DEXPECT=growing
    -P ${CMAKE_CURRENT_SOURCE_DIR}/check_soak.cmake)
set_tests_properties(bench.soak_flat bench.soak_unretained_grows PROPERTIES LABELS bench
  TIMEOUT 300)
