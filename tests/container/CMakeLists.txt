# Container and deployment tests (label `container`).
add_test(NAME container.k8s_manifests
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/k8s-validate.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(container.k8s_manifests PROPERTIES LABELS container TIMEOUT 600)

# The images are built once per ctest run (the fixture) and shared by the farm, compose and
# Kubernetes tests. Their tag is derived from the build folder, so that two clones testing at
# the same time on one machine do not use each other's images.
string(SHA1 _build_hash "${CMAKE_BINARY_DIR}")
string(SUBSTRING "${_build_hash}" 0 10 _tag)
set(_tag "test-${_tag}")
set(_dir ${CMAKE_CURRENT_SOURCE_DIR})

# The images hold this tree's binaries (deploy/Dockerfile with BINARIES=prebuilt).
add_test(NAME container.images
  COMMAND ${_dir}/build-images.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/bin ${_tag})
add_test(NAME container.images_remove COMMAND ${_dir}/remove-images.sh ${PROJECT_SOURCE_DIR} ${_tag})
set_tests_properties(container.images PROPERTIES FIXTURES_SETUP tessera_images TIMEOUT 2400)
set_tests_properties(container.images_remove PROPERTIES FIXTURES_CLEANUP tessera_images TIMEOUT 120)

add_test(NAME container.farm
  COMMAND ${_dir}/run.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/bin ${_tag})
add_test(NAME container.compose
  COMMAND ${_dir}/compose.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/bin ${_tag})
add_test(NAME container.kube_play
  COMMAND ${_dir}/kube-play.sh ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/bin ${_tag})
set_tests_properties(container.farm container.compose container.kube_play PROPERTIES
  FIXTURES_REQUIRED tessera_images TIMEOUT 600)
set_tests_properties(container.images container.images_remove container.farm container.compose
  container.kube_play PROPERTIES LABELS container SKIP_RETURN_CODE 77)
# Each runs a farm on this machine's cores; side by side they would only slow each other down.
# The image build waits mostly on apt and the disk, so it runs beside other tests.
set_tests_properties(container.farm container.compose container.kube_play PROPERTIES
  RUN_SERIAL TRUE)
