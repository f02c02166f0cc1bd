# All third-party dependencies, found once for the whole tree. Every one comes from a
# Debian 12 package installed by scripts/setup.sh.
find_package(Threads REQUIRED)
find_package(embree 3 CONFIG REQUIRED)
find_package(OpenEXR 3 CONFIG REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
find_package(PNG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(pugixml CONFIG REQUIRED)
find_package(CLI11 CONFIG QUIET)
find_package(fmt CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(GTest CONFIG REQUIRED)
find_package(benchmark CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(SQLite3 REQUIRED)
# Debian ships no protobuf CMake config; CMake's own FindProtobuf module does the job.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(Boost 1.74 REQUIRED CONFIG)
# Google Highway: SIMD kernels compiled for several instruction sets, one picked at run time.
find_package(hwy CONFIG REQUIRED)
# Debian's cpp-httplib is a compiled library (libcpp-httplib.so) whose pkg-config flags carry
# the feature macros it was built with, which the header's declarations depend on.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
# libdeflate inflates a tile's zlib chunks in about two thirds of zlib's time (the coordinator
# decodes every result).
pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET GLOBAL libdeflate)

# Debian's OpenImageIO export names /usr/include/opencv4 even when OpenCV's headers are not
# installed, which makes every consumer fail to configure: keep only directories that exist.
get_target_property(_oiio_inc OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
if(_oiio_inc)
  set(_kept "")
  foreach(_d IN LISTS _oiio_inc)
    if(EXISTS "${_d}" OR _d MATCHES "^\\$<")
      list(APPEND _kept "${_d}")
    endif()
  endforeach()
  set_target_properties(OpenImageIO::OpenImageIO PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
endif()

# CLI11 is header-only; Debian 12's package may lack a CMake config.
if(NOT TARGET CLI11::CLI11)
  find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
  add_library(CLI11::CLI11 INTERFACE IMPORTED)
  set_target_properties(CLI11::CLI11 PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${CLI11_INCLUDE_DIR}")
endif()
