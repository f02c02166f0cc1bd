# The renderer: one file per plugin, registered by static initialisers, and a new plugin is
# one new file. An object library, so that every consumer links every object file: from a
# static archive the linker would drop the registrations nothing refers to. Headers are
# included as "tessera/render/<folder>/<name>.h".
file(GLOB_RECURSE TESSERA_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(tessera_renderer OBJECT ${TESSERA_RENDER_SOURCES})
target_include_directories(tessera_renderer PUBLIC include)
# Boost.Math (header-only) supplies the Student-t and chi-square distributions of nori_tests/.
target_link_libraries(tessera_renderer PUBLIC tessera_common embree TBB::tbb pugixml::pugixml
  fmt::fmt Boost::headers hwy::hwy)
# Highway kernels: each such file includes itself once per instruction set (foreach_target.h,
# found through HWY_TARGET_INCLUDE relative to src/), which a unity build would break.
set(TESSERA_RENDER_HWY_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/samplers/sample_kernels.cpp)
set_source_files_properties(${TESSERA_RENDER_HWY_SOURCES} PROPERTIES
  SKIP_UNITY_BUILD_INCLUSION ON INCLUDE_DIRECTORIES ${CMAKE_CURRENT_SOURCE_DIR}/src)
