# Comparison with an independent renderer (label `reference`): Tessera's path_mis against
# Mitsuba 3 (scalar_rgb, path, max_depth -1, box filter on both sides) on scenes/cbox, by
# relMSE against a bound derived from both renderers' seed-to-seed noise
# (bench/compare/reference.py). Mitsuba is pip-installed into the project venv by the driver.
add_test(NAME reference.mitsuba.cbox_path_mis
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/run_mitsuba_compare.sh ${PROJECT_SOURCE_DIR}
          $<TARGET_FILE:tessera> ${CMAKE_CURRENT_BINARY_DIR}/mitsuba-cbox)
set_tests_properties(reference.mitsuba.cbox_path_mis PROPERTIES
  LABELS reference SKIP_RETURN_CODE 77 TIMEOUT 300)
