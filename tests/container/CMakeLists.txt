# Container and deployment tests (label `container`).
add_test(NAME container.k8s_manifests
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/k8s-validate.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(container.k8s_manifests PROPERTIES LABELS container TIMEOUT 600)

# Builds both images (a full compile inside the build stage) and runs a farm in containers.
add_test(NAME container.farm
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/bin)
set_tests_properties(container.farm PROPERTIES LABELS container TIMEOUT 2400
  SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
