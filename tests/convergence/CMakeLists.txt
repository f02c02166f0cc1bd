# Convergence logs, the report's analysis and the error estimator.
include(GoogleTest)
add_executable(tessera_convergence_unit unit_convergence.cpp)
target_link_libraries(tessera_convergence_unit PRIVATE tessera_common GTest::gtest_main)
gtest_discover_tests(tessera_convergence_unit PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
