# The renderer: one file per plugin, registered by static initialisers, and a new plugin is
# one new file. An object library, so that every consumer links every object file: from a
# static archive the linker would drop the registrations nothing refers to. Headers are
# included as "tessera/render/<folder>/<name>.h".
#
# The guide of path_guided (src/guiding: the SD-tree, its wire format and its parameters) is a
# static library of its own, without Embree or TBB: a farm's coordinator adds the units'
# statistics and learns the next guide with it, and links nothing else of the renderer.
file(GLOB TESSERA_GUIDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/guiding/*.cpp)
add_library(tessera_guiding STATIC ${TESSERA_GUIDING_SOURCES})
target_include_directories(tessera_guiding PUBLIC include)
# tessera_common: tessera::Error (and fmt) for the wire format's messages.
target_link_libraries(tessera_guiding PUBLIC tessera_common)

file(GLOB_RECURSE TESSERA_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(REMOVE_ITEM TESSERA_RENDER_SOURCES ${TESSERA_GUIDING_SOURCES})
add_library(tessera_renderer OBJECT ${TESSERA_RENDER_SOURCES})
target_include_directories(tessera_renderer PUBLIC include)
# Boost.Math (header-only) supplies the Student-t and chi-square distributions of nori_tests/.
target_link_libraries(tessera_renderer PUBLIC tessera_guiding tessera_common embree TBB::tbb
  pugixml::pugixml fmt::fmt Boost::headers hwy::hwy)
# Highway kernels: each such file includes itself once per instruction set (foreach_target.h,
# found through HWY_TARGET_INCLUDE relative to src/), which a unity build would break.
set(TESSERA_RENDER_HWY_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/samplers/sample_kernels.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/camera/perspective_kernels.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/core/warp_kernels.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/emitters/area_light_kernels.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/geometry/emitter_kernels.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/geometry/hit_kernels.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/geometry/spawn_kernels.cpp)
set_source_files_properties(${TESSERA_RENDER_HWY_SOURCES} PROPERTIES
  SKIP_UNITY_BUILD_INCLUSION ON INCLUDE_DIRECTORIES ${CMAKE_CURRENT_SOURCE_DIR}/src)
# No multiply and add is fused into one rounding: the SIMD kernels compute what the scalar
# code computes bit for bit only if neither side fuses (targets with FMA would otherwise fuse
# in the kernels, and compilers for other architectures in the scalar code too).
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(tessera_renderer PRIVATE -ffp-contract=off)
endif()
