# Docs written from the sources: the test fails when the checked-in text is out of date
# (regenerate with the command the failure prints).
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME unit.docs.plugin_table
  COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tools/plugin_table.py --check)
set_tests_properties(unit.docs.plugin_table PROPERTIES LABELS "unit;docs")
