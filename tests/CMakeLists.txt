# One folder per kind of test; each labels its tests (unit, statistical, nori, integration,
# container, stability, reference, ...) so that `ctest -L LABEL` runs a part alone.
#
# Every test is named LABEL.GROUP.CASE: unit.Accumulator.AddsTilesAndDividesOnce,
# integration.farm.one_worker, nori.scene.epfl/pa1/bunny.own. A failure names its case, and
# `ctest -R` patterns read like `ctest -L` ones.
set(TESSERA_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "Read-only shared test data (Nori scenes)")
set(TESSERA_SCENES_DIR "${PROJECT_SOURCE_DIR}/scenes")
include(GoogleTest)
# One ctest per GoogleTest case of `target`, named LABEL.Suite.Test and labelled `label`.
# Options: WORKING_DIRECTORY dir, TIMEOUT seconds, EXTRA_ARGS arguments for every run;
# SKIPPABLE: a case that calls GTEST_SKIP (missing shared data) is reported as skipped, not
# as passed.
function(tessera_gtests target label)
  cmake_parse_arguments(PARSE_ARGV 2 _g "SKIPPABLE" "WORKING_DIRECTORY;TIMEOUT" "EXTRA_ARGS")
  set(_opts TEST_PREFIX "${label}." DISCOVERY_TIMEOUT 60)
  if(_g_WORKING_DIRECTORY)
    list(APPEND _opts WORKING_DIRECTORY ${_g_WORKING_DIRECTORY})
  endif()
  if(_g_EXTRA_ARGS)
    list(APPEND _opts EXTRA_ARGS ${_g_EXTRA_ARGS})
  endif()
  set(_props LABELS ${label})
  if(_g_TIMEOUT)
    list(APPEND _props TIMEOUT ${_g_TIMEOUT})
  endif()
  if(_g_SKIPPABLE)
    list(APPEND _props SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
  endif()
  gtest_discover_tests(${target} ${_opts} PROPERTIES ${_props})
endfunction()

# Helpers every test folder may include (tests/common: no targets of its own).
include_directories(${CMAKE_CURRENT_SOURCE_DIR}/common)
file(GLOB _test_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(_d IN LISTS _test_dirs)
  if(IS_DIRECTORY ${_d} AND EXISTS ${_d}/CMakeLists.txt)
    add_subdirectory(${_d})
  endif()
endforeach()
