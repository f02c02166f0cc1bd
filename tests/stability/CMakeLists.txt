# Numerical-stability suite: one GoogleTest case per stiff or extreme case, each its own
# ctest (stability.Paths.GlassFurnace, ...). Every case generates its own scene or geometry
# at run time into its own work folder, records rows (expected, measured, tolerance,
# invalid samples) and prints them. `cmake --build build --target stability-doc` runs the
# whole suite at once and writes the table to docs/stability.md.
add_executable(stability_tests
  harness.cpp main.cpp scenes.cpp
  test_geometry.cpp test_scale.cpp test_bsdf.cpp test_lights.cpp test_scenes.cpp test_paths.cpp test_invalid.cpp)
target_link_libraries(stability_tests PRIVATE tessera_renderer GTest::gtest)
add_dependencies(stability_tests tessera)
set(_work ${CMAKE_CURRENT_BINARY_DIR}/work)
tessera_gtests(stability_tests stability TIMEOUT 600
  EXTRA_ARGS --work-dir ${_work} --tessera $<TARGET_FILE:tessera> --scenes ${TESSERA_SCENES_DIR})
add_custom_target(stability-doc
  COMMAND stability_tests --work-dir ${_work} --markdown ${PROJECT_SOURCE_DIR}/docs/stability.md
          --tessera $<TARGET_FILE:tessera> --scenes ${TESSERA_SCENES_DIR}
  DEPENDS stability_tests tessera
  COMMENT "Running the stability suite and writing docs/stability.md")
