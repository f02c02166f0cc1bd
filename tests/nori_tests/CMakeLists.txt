# Nori <test> files run by `tessera test` (label `nori`): the shared corpus's test files
# (skipped with a message when ${TESSERA_SHARED_DIR} is absent or a mesh is missing) and the
# project's own under scenes/tests/ and scenes/furnace/ (never skipped). Each file states its
# significance level (0.01 unless set) and is Sidak-corrected over its cases; every file uses
# a fixed seed (tessera test --seed defaults to 0).
find_package(Python3 COMPONENTS Interpreter REQUIRED)
set(_corpus "${TESSERA_SHARED_DIR}/nori-scenes")
set(_driver "${CMAKE_CURRENT_SOURCE_DIR}/run_test_file.py")

function(_tessera_test_file name file)
  add_test(NAME ${name}
    COMMAND ${Python3_EXECUTABLE} ${_driver} --tessera $<TARGET_FILE:tessera> --file ${file} ${ARGN})
  set_tests_properties(${name} PROPERTIES LABELS nori SKIP_RETURN_CODE 77 TIMEOUT 300)
endfunction()

# The same t-tests with the sobol sampler replacing each scene's own (label `statistical`):
# its images must be unbiased for every integrator the files cover. The chi2 tests draw
# directions from the BSDF alone (no sampler), so only the t-test files are repeated.
function(_tessera_sobol_test_file name file)
  add_test(NAME ${name}
    COMMAND ${Python3_EXECUTABLE} ${_driver} --tessera $<TARGET_FILE:tessera> --file ${file}
            --sampler sobol ${ARGN})
  set_tests_properties(${name} PROPERTIES LABELS statistical SKIP_RETURN_CODE 77 TIMEOUT 300)
endfunction()

# The corpus's <test> files, named explicitly so that a corpus missing on this machine still
# shows up as skipped tests rather than as no tests.
set(_corpus_tests
  epfl/pa4/tests/test-mesh.xml
  epfl/pa4/tests/test-mesh-furnace.xml
  epfl/pa5/tests/chi2test-microfacet.xml
  epfl/pa5/tests/test-direct.xml
  epfl/pa5/tests/test-furnace.xml
  epfl/pa5/tests/ttest-microfacet.xml
  eth2015/pa1/test-av.xml
  eth2015/pa1/test-direct.xml
  eth2015/pa1/test-sponza.xml
  eth2015/pa4/tests/test-direct.xml
  eth2015/pa4/tests/test-furnace.xml)
foreach(_rel IN LISTS _corpus_tests)
  string(REGEX REPLACE "\\.xml$" "" _case "${_rel}")
  _tessera_test_file(nori.test.${_case} "${_corpus}/${_rel}")
  if(NOT _rel MATCHES "chi2test")
    _tessera_sobol_test_file(statistical.nori_test_sobol.${_case} "${_corpus}/${_rel}")
  endif()
endforeach()

file(GLOB _own CONFIGURE_DEPENDS
  "${TESSERA_SCENES_DIR}/tests/*.xml" "${TESSERA_SCENES_DIR}/furnace/*.xml")
list(SORT _own)
foreach(_xml IN LISTS _own)
  file(RELATIVE_PATH _rel "${TESSERA_SCENES_DIR}" "${_xml}")
  string(REGEX REPLACE "\\.xml$" "" _case "${_rel}")
  _tessera_test_file(nori.test.own/${_case} "${_xml}" --own)
  if(NOT _rel MATCHES "chi2test")
    _tessera_sobol_test_file(statistical.nori_test_sobol.own/${_case} "${_xml}" --own)
  endif()
endforeach()

# Image orientation against what Nori itself renders from its scenes (needs the corpus;
# reported as skipped with the path when it is absent).
add_executable(tessera_nori_orientation_test orientation_test.cpp)
target_link_libraries(tessera_nori_orientation_test PRIVATE tessera_renderer tessera_common
                      GTest::gtest_main)
target_compile_definitions(tessera_nori_orientation_test PRIVATE
  TESSERA_SHARED_DIR="${TESSERA_SHARED_DIR}")
tessera_gtests(tessera_nori_orientation_test nori SKIPPABLE)
