# Unit tests: one ctest per GoogleTest case, label `unit`.
file(GLOB _unit_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(tessera_unit_tests ${_unit_sources})
target_link_libraries(tessera_unit_tests PRIVATE tessera_renderer tessera_common GTest::gtest_main)
target_compile_definitions(tessera_unit_tests PRIVATE
  TESSERA_SCENES_DIR="${TESSERA_SCENES_DIR}")
tessera_gtests(tessera_unit_tests unit)
# The CLI tests run the `tessera` program itself.
target_compile_definitions(tessera_unit_tests PRIVATE TESSERA_BIN="$<TARGET_FILE:tessera>")
add_dependencies(tessera_unit_tests tessera)
