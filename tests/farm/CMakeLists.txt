# The coordinator's state machine and the digest code, in-process (label unit).
# Every *_test.cpp of this folder: a new suite is one new file.
file(GLOB _farm_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(tessera_farm_tests ${_farm_tests})
target_link_libraries(tessera_farm_tests PRIVATE tessera_coordinator_core GTest::gtest_main
  PkgConfig::HTTPLIB)
tessera_gtests(tessera_farm_tests unit WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
