# Every client/src/cmd_*.cpp is one subcommand (see commands.h); other .cpp files are helpers.
file(GLOB TESSERA_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_executable(tessera ${TESSERA_CLIENT_SOURCES})
target_include_directories(tessera PRIVATE src)
target_link_libraries(tessera PRIVATE tessera_renderer tessera_common CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO)
# Libraries other parts of the tree add to the client (e.g. the farm's gRPC client code).
if(TARGET tessera_client_extra)
  target_link_libraries(tessera PRIVATE tessera_client_extra)
endif()
