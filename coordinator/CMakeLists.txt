# The coordinator: scheduler, merger, gRPC services and the HTTP dashboard. It never links
# Embree: only the common library, the guide of path_guided (tessera_guiding) and the protocol.
file(GLOB _coord_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(REMOVE_ITEM _coord_sources ${CMAKE_CURRENT_SOURCE_DIR}/src/main.cpp)

# The dashboard's files are compiled in, so the binary serves them wherever it runs.
set(_web_files index.html app.js plots.js style.css unitlog.js)
set(_web_deps "")
foreach(_f IN LISTS _web_files)
  list(APPEND _web_deps ${CMAKE_CURRENT_SOURCE_DIR}/web/${_f})
endforeach()
set(_web_cpp ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp)
list(JOIN _web_files "," _web_arg)
add_custom_command(OUTPUT ${_web_cpp}
  COMMAND ${CMAKE_COMMAND} -DSRC_DIR=${CMAKE_CURRENT_SOURCE_DIR}/web -DOUT=${_web_cpp}
    -DFILES=${_web_arg} -P ${CMAKE_CURRENT_SOURCE_DIR}/web/embed.cmake
  DEPENDS ${_web_deps} ${CMAKE_CURRENT_SOURCE_DIR}/web/embed.cmake
  COMMENT "Embedding the dashboard's files" VERBATIM)

add_library(tessera_coordinator_core STATIC ${_coord_sources} ${_web_cpp})
target_include_directories(tessera_coordinator_core PUBLIC src)
target_link_libraries(tessera_coordinator_core PUBLIC tessera_farm tessera_common tessera_guiding spdlog::spdlog
  Threads::Threads PkgConfig::LIBDEFLATE SQLite::SQLite3 tessera_farm_metrics
  PRIVATE PkgConfig::HTTPLIB nlohmann_json::nlohmann_json pugixml::pugixml)

add_executable(tessera-coordinator src/main.cpp)
target_link_libraries(tessera-coordinator PRIVATE tessera_coordinator_core CLI11::CLI11
  absl::synchronization)
