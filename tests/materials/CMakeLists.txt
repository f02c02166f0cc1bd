# Materials and path tracers. `unit`: closed-form checks of the BSDFs (Fresnel lobes, microfacet
# eval/pdf/sample consistency) and of the statistics code behind `tessera test`.
# `statistical`: integrator agreement on the project's Cornell box and the MIS comparison on
# the shared Veach scene (fixed seeds; significance stated in each test).
add_executable(tessera_materials_unit_tests bsdf_unit_test.cpp)
target_link_libraries(tessera_materials_unit_tests PRIVATE tessera_renderer tessera_common
  GTest::gtest_main)
tessera_gtests(tessera_materials_unit_tests unit)

add_executable(tessera_materials_statistical_tests integrator_stat_test.cpp)
target_link_libraries(tessera_materials_statistical_tests PRIVATE tessera_renderer
  tessera_common GTest::gtest_main)
target_compile_definitions(tessera_materials_statistical_tests PRIVATE
  TESSERA_SCENES_DIR="${TESSERA_SCENES_DIR}" TESSERA_SHARED_DIR="${TESSERA_SHARED_DIR}")
tessera_gtests(tessera_materials_statistical_tests statistical)

add_executable(tessera_wavefront_tests wavefront_test.cpp)
target_link_libraries(tessera_wavefront_tests PRIVATE tessera_renderer tessera_common
  GTest::gtest_main)
target_compile_definitions(tessera_wavefront_tests PRIVATE
  TESSERA_SCENES_DIR="${TESSERA_SCENES_DIR}")
tessera_gtests(tessera_wavefront_tests statistical)
