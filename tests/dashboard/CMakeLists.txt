# The coordinator's dashboard and /metrics: in-process unit tests (label unit).
add_executable(tessera_dashboard_tests dashboard_test.cpp)
target_link_libraries(tessera_dashboard_tests PRIVATE tessera_coordinator_core PkgConfig::HTTPLIB
  nlohmann_json::nlohmann_json GTest::gtest_main)
target_include_directories(tessera_dashboard_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/farm)
tessera_gtests(tessera_dashboard_tests unit WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

# Against a running coordinator and worker on loopback (label integration).
find_package(Python3 COMPONENTS Interpreter REQUIRED)
set(_small ${PROJECT_SOURCE_DIR}/tests/integration/scenes/small/small.xml)
foreach(_c api auth)
  add_test(NAME integration.dashboard.${_c}
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/api_test.py --case ${_c}
      --bin $<TARGET_FILE_DIR:tessera> --scene ${_small} --work ${CMAKE_CURRENT_BINARY_DIR}/work-${_c})
  set_tests_properties(integration.dashboard.${_c} PROPERTIES LABELS integration TIMEOUT 240)
endforeach()

# The page in headless Chromium over the DevTools protocol; screenshots land in
# <build>/tests/dashboard/work-browser/ (dashboard.png, dashboard-cancelled.png).
add_test(NAME integration.dashboard.browser
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/run_browser_test.sh ${PROJECT_SOURCE_DIR}
    --bin $<TARGET_FILE_DIR:tessera> --scene ${_small} --work ${CMAKE_CURRENT_BINARY_DIR}/work-browser)
set_tests_properties(integration.dashboard.browser PROPERTIES LABELS integration TIMEOUT 300
  SKIP_RETURN_CODE 77)
