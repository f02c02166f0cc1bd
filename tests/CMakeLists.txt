# One folder per kind of test; each labels its tests (unit, statistical, nori, integration,
# container, stability, reference, ...) so that `ctest -L LABEL` runs a part alone.
set(TESSERA_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "Read-only shared test data (Nori scenes)")
set(TESSERA_SCENES_DIR "${PROJECT_SOURCE_DIR}/scenes")
file(GLOB _test_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(_d IN LISTS _test_dirs)
  if(IS_DIRECTORY ${_d} AND EXISTS ${_d}/CMakeLists.txt)
    add_subdirectory(${_d})
  endif()
endforeach()
