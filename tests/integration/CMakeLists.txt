# Two-process farm tests: a Python (stdlib only) driver starts a coordinator and workers on
# 127.0.0.1 with ephemeral ports, runs one scenario, and stops every process it started.
add_executable(tessera-compare-exr compare_exr.cpp)
target_link_libraries(tessera-compare-exr PRIVATE tessera_common)

find_package(Python3 COMPONENTS Interpreter REQUIRED)
# The cases of a driver script: the names it prints with --list (its case_* functions), so
# a case is added in the script alone. CMake configures again when the script changes.
function(tessera_driver_cases out driver)
  execute_process(COMMAND ${Python3_EXECUTABLE} ${driver} --list
    OUTPUT_VARIABLE _list RESULT_VARIABLE _rc OUTPUT_STRIP_TRAILING_WHITESPACE)
  if(NOT _rc EQUAL 0 OR _list STREQUAL "")
    message(FATAL_ERROR "${driver} --list failed (${_rc})")
  endif()
  string(REPLACE "\n" ";" _list "${_list}")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${driver})
  set(${out} ${_list} PARENT_SCOPE)
endfunction()

# One ctest per case of each driver, named integration.GROUP.CASE: farm_test.py (what a job
# goes through), security_test.py (tokens, TLS), ops_test.py (day-to-day operation: one
# coordinator per port and state, CLI codes and JSON, watch's ETA, Ctrl-C, job control, the
# EXR header), farm_log_test.py (a job's convergence log: submit --reference, report JOB,
# fetch --log), retention_test.py (ended jobs beyond --retain-jobs and --retain-seconds),
# client_test.py (what the client says and writes around a job: cancel, plots),
# unit_log_test.py (a unit's log: units JOB --log UNIT), workers_test.py (host facts,
# versions, pools and tags, worker unblock), pause_extend_test.py (pause, resume, extend).
# All share farm_harness.py.
foreach(_group farm security ops farm_log retention client unit_log workers pause_extend)
  set(_driver ${CMAKE_CURRENT_SOURCE_DIR}/${_group}_test.py)
  tessera_driver_cases(_cases ${_driver})
  foreach(_c IN LISTS _cases)
    add_test(NAME integration.${_group}.${_c}
      COMMAND ${Python3_EXECUTABLE} ${_driver}
        --bin $<TARGET_FILE_DIR:tessera> --scenes ${CMAKE_CURRENT_SOURCE_DIR}/scenes
        --work ${CMAKE_CURRENT_BINARY_DIR}/work --case ${_c})
    set_tests_properties(integration.${_group}.${_c} PROPERTIES LABELS integration TIMEOUT 300
      SKIP_RETURN_CODE 77)
  endforeach()
endforeach()
