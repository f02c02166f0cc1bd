# The worker's Prometheus endpoint, scraped while a real coordinator and worker render a job.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME integration.worker_metrics
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/worker_metrics_test.py
    --bin $<TARGET_FILE_DIR:tessera>
    --scene ${PROJECT_SOURCE_DIR}/tests/integration/scenes/small/small.xml
    --work ${CMAKE_CURRENT_BINARY_DIR}/work)
set_tests_properties(integration.worker_metrics PROPERTIES LABELS integration TIMEOUT 240)
