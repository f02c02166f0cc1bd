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
