# Statistical tests (label `statistical`): fixed seeds, significance levels stated in each file.
file(GLOB _stat_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(tessera_statistical_tests ${_stat_sources})
target_link_libraries(tessera_statistical_tests PRIVATE
  tessera_renderer tessera_common Boost::headers GTest::gtest_main)
target_compile_definitions(tessera_statistical_tests PRIVATE
  TESSERA_SCENES_DIR="${TESSERA_SCENES_DIR}")
tessera_gtests(tessera_statistical_tests statistical)
