# The renderer library: one file per plugin, registered by static initialisers, so the
# library is linked whole (see tessera_link_renderer) and a new plugin is one new file.
file(GLOB TESSERA_RENDER_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/src/*/*.cpp)
add_library(tessera_render STATIC ${TESSERA_RENDER_SOURCES})
# Boost.Math (header-only) supplies the Student-t and chi-square distributions of nori_tests/.
find_package(Boost 1.74 REQUIRED CONFIG)
target_include_directories(tessera_render PUBLIC src)
target_link_libraries(tessera_render PUBLIC tessera_common embree TBB::tbb pugixml::pugixml fmt::fmt Boost::headers)

# Consumers must take every object file, or the registrations are dropped by the linker.
add_library(tessera_renderer INTERFACE)
target_link_libraries(tessera_renderer INTERFACE "$<LINK_LIBRARY:WHOLE_ARCHIVE,tessera_render>")
