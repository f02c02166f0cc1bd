# The coordinator: scheduler, merger and gRPC services. It never links Embree: only the
# common library and the protocol.
file(GLOB _coord_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(REMOVE_ITEM _coord_sources ${CMAKE_CURRENT_SOURCE_DIR}/src/main.cpp)
add_library(tessera_coordinator_core STATIC ${_coord_sources})
target_include_directories(tessera_coordinator_core PUBLIC src)
find_package(ZLIB REQUIRED)
find_package(SQLite3 REQUIRED)
target_link_libraries(tessera_coordinator_core PUBLIC tessera_farm_common tessera_common spdlog::spdlog
  Threads::Threads ZLIB::ZLIB SQLite::SQLite3)

add_executable(tessera-coordinator src/main.cpp)
target_link_libraries(tessera-coordinator PRIVATE tessera_coordinator_core CLI11::CLI11)
