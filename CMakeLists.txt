cmake_minimum_required(VERSION 3.25)
project(Tessera VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  # Paths relative to the tree and the compiler judged by content: a clone elsewhere, or the
  # container build stage with the host's cache mounted, then hits the same cache entries.
  # ccache also hashes the locale variables (they change the compiler's messages): one fixed
  # locale, so that the image build (no LANG) hits what the host build compiled.
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env --unset=LC_ALL --unset=LC_CTYPE
      --unset=LC_MESSAGES LANG=C.UTF-8 CCACHE_BASEDIR=${PROJECT_SOURCE_DIR}
      CCACHE_COMPILERCHECK=content ${CCACHE_PROGRAM})
endif()

set(TESSERA_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address;undefined")
add_compile_options(-Wall -Wextra)
if(TESSERA_SANITIZE)
  list(JOIN TESSERA_SANITIZE "," _san)
  add_compile_options(-fsanitize=${_san} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${_san})
endif()

include(cmake/Dependencies.cmake)

enable_testing()

add_subdirectory(common)
add_subdirectory(proto)
add_subdirectory(farm)
add_subdirectory(render)
add_subdirectory(worker)
add_subdirectory(coordinator)
add_subdirectory(client)
# libFuzzer targets (clang only); fuzz/run.sh configures a separate build with this on. The
# tests build their replay twins instead (fuzz/CMakeLists.txt).
option(TESSERA_FUZZ "Build the libFuzzer targets of fuzz/" OFF)
option(TESSERA_BUILD_TESTS "Build the tests and benchmarks" ON)
if(TESSERA_FUZZ OR TESSERA_BUILD_TESTS)
  add_subdirectory(fuzz)
endif()
if(TESSERA_BUILD_TESTS)
  add_subdirectory(tests)
  add_subdirectory(bench)
endif()
