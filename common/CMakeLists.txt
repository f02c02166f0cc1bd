# The commit is read when CMake configures (a later commit shows after the next configure);
# a tree that is not a git checkout says "unknown". The generated file is rewritten only
# when its text changes, and nothing else depends on the commit.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
  OUTPUT_VARIABLE TESSERA_GIT_COMMIT RESULT_VARIABLE _git_rc ERROR_QUIET
  OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT _git_rc EQUAL 0 OR TESSERA_GIT_COMMIT STREQUAL "")
  set(TESSERA_GIT_COMMIT unknown)
endif()
configure_file(src/build_info.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp @ONLY)

# Pieces shared by the client, the worker and the coordinator. No Embree here: the
# coordinator links only this and the protocol.
add_library(tessera_common STATIC
  src/error.cpp
  src/weighted_tile.cpp
  src/accumulator.cpp
  src/image.cpp
  src/tiling.cpp
  src/convergence.cpp
  src/error_estimator.cpp
  src/digest.cpp
  src/file.cpp
  src/filter_shape.cpp
  src/filter_sampler.cpp
  src/job/unit_book.cpp
  src/job/refinement.cpp
  src/job/merge_buffer.cpp
  src/job/job_image.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp
)
target_include_directories(tessera_common PUBLIC include)
target_link_libraries(tessera_common PUBLIC fmt::fmt OpenEXR::OpenEXR PRIVATE PNG::PNG OpenSSL::Crypto PkgConfig::LIBDEFLATE)
target_compile_definitions(tessera_common PUBLIC TESSERA_VERSION="${PROJECT_VERSION}")
