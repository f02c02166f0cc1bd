# Malformed scenes and meshes (cases/, expectations in cases.tsv, both written by
# generate.py): each must be refused at the right FILE:LINE with a clear message, by
# `tessera render` and in-process, without a crash. One ctest for all, label `unit`.
add_executable(tessera_bad_scenes_test bad_scenes_test.cpp)
target_link_libraries(tessera_bad_scenes_test PRIVATE tessera_renderer tessera_common)
add_dependencies(tessera_bad_scenes_test tessera)
add_test(NAME unit.bad_scenes
  COMMAND tessera_bad_scenes_test $<TARGET_FILE:tessera>
    ${CMAKE_CURRENT_SOURCE_DIR}/cases.tsv ${CMAKE_CURRENT_SOURCE_DIR}/cases
    ${CMAKE_CURRENT_BINARY_DIR}/work)
set_tests_properties(unit.bad_scenes PROPERTIES LABELS unit TIMEOUT 300)

# A few of them through a farm (coordinator + worker on loopback), submitted unchecked: the
# worker must report each as a failed job carrying the message, and stay up.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME integration.farm.bad_scenes
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/farm_bad_scenes.py
    --bin $<TARGET_FILE_DIR:tessera> --cases ${CMAKE_CURRENT_SOURCE_DIR}/cases
    --list ${CMAKE_CURRENT_SOURCE_DIR}/cases.tsv --work ${CMAKE_CURRENT_BINARY_DIR}/farm-work)
set_tests_properties(integration.farm.bad_scenes PROPERTIES LABELS integration TIMEOUT 300)
