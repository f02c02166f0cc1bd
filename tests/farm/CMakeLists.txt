# The coordinator's state machine and the digest code, in-process (label unit).
add_executable(tessera_farm_tests coordinator_test.cpp digest_test.cpp health_test.cpp
  auth_test.cpp persistence_test.cpp hostile_test.cpp operations_test.cpp json_test.cpp
  job_log_test.cpp lease_table_test.cpp scheduler_test.cpp checkpoint_test.cpp
  lease_batch_test.cpp result_batch_test.cpp retention_test.cpp unit_book_test.cpp
  job_view_test.cpp job_table_test.cpp worker_registry_test.cpp event_log_test.cpp
  managers_test.cpp tile_estimates_test.cpp)
target_link_libraries(tessera_farm_tests PRIVATE tessera_coordinator_core GTest::gtest_main
  PkgConfig::HTTPLIB)
tessera_gtests(tessera_farm_tests unit WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
