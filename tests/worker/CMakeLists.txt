# The worker's own parts that run without a coordinator (label unit).
add_executable(tessera_worker_tests unit_log_test.cpp ${PROJECT_SOURCE_DIR}/worker/src/unit_log.cpp)
target_include_directories(tessera_worker_tests PRIVATE ${PROJECT_SOURCE_DIR}/worker/src)
target_link_libraries(tessera_worker_tests PRIVATE tessera_farm spdlog::spdlog GTest::gtest_main
  Threads::Threads)
tessera_gtests(tessera_worker_tests unit)
