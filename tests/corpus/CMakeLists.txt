# The shared Nori corpus (label `nori`): every scene file with a <scene> root renders at 1 spp
# and low resolution with its own integrator and with direct_mis; see render_nori_scene.py
# for what counts as skipped (exit 77). The corpus is read in place, never copied.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
set(_corpus "${TESSERA_SHARED_DIR}/nori-scenes")
set(_driver "${CMAKE_CURRENT_SOURCE_DIR}/render_nori_scene.py")
set(_out "${CMAKE_CURRENT_BINARY_DIR}/out")

function(_tessera_nori_test name scene integrator)
  add_test(NAME ${name}
    COMMAND ${Python3_EXECUTABLE} ${_driver} --tessera $<TARGET_FILE:tessera>
            --scene ${scene} --corpus ${_corpus} --out ${_out} --integrator ${integrator})
  set_tests_properties(${name} PROPERTIES LABELS nori SKIP_RETURN_CODE 77 TIMEOUT 120)
endfunction()

if(NOT IS_DIRECTORY "${_corpus}")
  message(STATUS "Nori corpus not found at ${_corpus}: the nori tests will report SKIPPED")
  _tessera_nori_test(nori.scene.corpus_absent "${_corpus}/absent.xml" own)
else()
  file(GLOB_RECURSE _scenes CONFIGURE_DEPENDS "${_corpus}/*.xml")
  list(SORT _scenes)
  foreach(_xml IN LISTS _scenes)
    file(READ "${_xml}" _head LIMIT 4000)
    # The root is whichever of <scene> and <test> comes first (a <test> file nests scenes);
    # <test> files belong to the test-file suite. The driver re-checks the root.
    string(FIND "${_head}" "<scene" _scene_at)
    string(FIND "${_head}" "<test" _test_at)
    if(_scene_at EQUAL -1 OR (NOT _test_at EQUAL -1 AND _test_at LESS _scene_at))
      continue()
    endif()
    file(RELATIVE_PATH _rel "${_corpus}" "${_xml}")
    string(REGEX REPLACE "\\.xml$" "" _case "${_rel}")
    set(_own "")
    if(_head MATCHES "<integrator[ \t\r\n]+type=\"([^\"]*)\"")
      set(_own "${CMAKE_MATCH_1}")
    endif()
    _tessera_nori_test(nori.scene.${_case}.own "${_xml}" own)
    if(NOT _own STREQUAL "direct_mis")
      _tessera_nori_test(nori.scene.${_case}.direct_mis "${_xml}" direct_mis)
    endif()
  endforeach()
endif()
