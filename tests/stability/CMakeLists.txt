# Numerical-stability suite (issue 6): one GoogleTest case per stiff or extreme case. Every
# case generates its own scene or geometry at run time, records one row (expected, measured,
# tolerance, invalid samples) and the run prints the table. `cmake --build build --target
# stability-doc` reruns it and writes the table to docs/stability.md.
add_executable(stability_tests
  harness.cpp main.cpp scenes.cpp
  test_geometry.cpp test_scale.cpp test_bsdf.cpp test_lights.cpp test_scenes.cpp test_paths.cpp test_invalid.cpp)
target_link_libraries(stability_tests PRIVATE tessera_renderer GTest::gtest)
set(_work ${CMAKE_CURRENT_BINARY_DIR}/work)
add_test(NAME stability.suite
  COMMAND stability_tests --work-dir ${_work} --markdown ${CMAKE_CURRENT_BINARY_DIR}/stability.md
          --tessera $<TARGET_FILE:tessera> --scenes ${TESSERA_SCENES_DIR})
set_tests_properties(stability.suite PROPERTIES LABELS stability TIMEOUT 600)
add_custom_target(stability-doc
  COMMAND stability_tests --work-dir ${_work} --markdown ${PROJECT_SOURCE_DIR}/docs/stability.md
          --tessera $<TARGET_FILE:tessera> --scenes ${TESSERA_SCENES_DIR}
  DEPENDS stability_tests tessera
  COMMENT "Running the stability suite and writing docs/stability.md")
