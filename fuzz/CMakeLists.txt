# libFuzzer targets (issue 7), built only with -DTESSERA_FUZZ=ON by clang with
# TESSERA_SANITIZE="fuzzer-no-link;address;undefined" so that the libraries under test carry
# coverage and sanitizer instrumentation; fuzz/run.sh configures such a build.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "TESSERA_FUZZ needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}; "
                      "use fuzz/run.sh")
endif()

function(tessera_fuzz_target name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

tessera_fuzz_target(fuzz_scene tessera_renderer tessera_common)
tessera_fuzz_target(fuzz_obj tessera_renderer tessera_common)
tessera_fuzz_target(fuzz_tile_exr tessera_common)
tessera_fuzz_target(fuzz_jobspec tessera_coordinator_core tessera_farm)

# Writes seed inputs that exist only in memory otherwise: encoded tiles and JobSpecs.
add_executable(fuzz_seeds fuzz_seeds.cpp)
target_link_libraries(fuzz_seeds PRIVATE tessera_common tessera_farm tessera_proto)
