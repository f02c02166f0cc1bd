# The libFuzzer targets of fuzz/ and their replay twins.
#  - With -DTESSERA_FUZZ=ON (fuzz/run.sh configures such a build, with clang and
#    TESSERA_SANITIZE="fuzzer-no-link;address;undefined" so that the libraries under test
#    carry coverage and sanitizer instrumentation): fuzz_NAME, driven by libFuzzer.
#  - In the ordinary build (with the tests): fuzz_NAME_replay, the same harness under
#    replay_main.cpp, which runs given inputs through it: the ctest fuzz.replay replays the
#    seeds and fuzz/regressions/ with them on every test run, without that second build.
if(TESSERA_FUZZ AND NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "TESSERA_FUZZ needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}; "
                      "use fuzz/run.sh")
endif()

function(tessera_fuzz_target name)
  if(TESSERA_FUZZ)
    add_executable(${name} ${name}.cpp)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  else()
    set(name ${name}_replay)
    add_executable(${name} ${CMAKE_CURRENT_SOURCE_DIR}/${ARGV0}.cpp replay_main.cpp)
    target_link_libraries(${name} PRIVATE tessera_common)  # replay_main reads with readWholeFile
  endif()
  target_link_libraries(${name} PRIVATE ${ARGN})
endfunction()

tessera_fuzz_target(fuzz_scene tessera_renderer tessera_common)
tessera_fuzz_target(fuzz_obj tessera_renderer tessera_common)
tessera_fuzz_target(fuzz_tile_exr tessera_common)
tessera_fuzz_target(fuzz_jobspec tessera_coordinator_core tessera_farm)
tessera_fuzz_target(fuzz_complete tessera_coordinator_core tessera_farm)

# Writes seed inputs that exist only in memory otherwise: encoded tiles and JobSpecs.
add_executable(fuzz_seeds fuzz_seeds.cpp)
target_link_libraries(fuzz_seeds PRIVATE tessera_common tessera_farm tessera_proto)
