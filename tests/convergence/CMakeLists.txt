# Convergence logs, the report's analysis and the error estimator.
add_executable(tessera_convergence_unit unit_convergence.cpp)
target_link_libraries(tessera_convergence_unit PRIVATE tessera_common GTest::gtest_main)
tessera_gtests(tessera_convergence_unit unit)

# `tessera report` on a committed log, without the plot (no venv needed): the table row must
# carry the fitted slope and the efficiency of that log.
add_test(NAME unit.convergence.report_table
  COMMAND tessera report ${CMAKE_CURRENT_SOURCE_DIR}/data/sample.convergence.csv
          -o ${CMAKE_CURRENT_BINARY_DIR}/report-table --no-plot)
set_tests_properties(unit.convergence.report_table PROPERTIES LABELS unit
  PASS_REGULAR_EXPRESSION "\\| direct_ems \\| box.xml \\| true \\| 8 \\| 16.0 \\| [0-9.]+ \\| 0.003631 \\| [^|]+\\| – \\| [0-9.]+ \\| -0.9[0-9] \\|")

# The estimate against the true error, and target-error rendering, on the project's scenes
# (label `statistical`).
add_executable(tessera_convergence_stat stat_estimate.cpp stat_target.cpp stat_heavy.cpp
  stat_film.cpp)
target_link_libraries(tessera_convergence_stat PRIVATE tessera_renderer tessera_common GTest::gtest_main)
target_compile_definitions(tessera_convergence_stat PRIVATE TESSERA_SCENES_DIR="${TESSERA_SCENES_DIR}")
tessera_gtests(tessera_convergence_stat statistical)

# The CLI end to end: render with a log and a reference, report, target error (cheap: 32x32).
add_test(NAME integration.convergence.cli_render_log
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_render_log.sh $<TARGET_FILE:tessera>
          ${TESSERA_SCENES_DIR} ${CMAKE_CURRENT_BINARY_DIR}/cli-render-log)
set_tests_properties(integration.convergence.cli_render_log PROPERTIES LABELS integration)

add_test(NAME unit.convergence.diff_formats
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/diff_formats.sh $<TARGET_FILE:tessera>
          ${TESSERA_SCENES_DIR} ${CMAKE_CURRENT_BINARY_DIR}/diff-formats)
set_tests_properties(unit.convergence.diff_formats PROPERTIES LABELS unit)
