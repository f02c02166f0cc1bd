# Every client/src/cmd_*.cpp is one subcommand (see commands.h); other .cpp files are helpers.
file(GLOB TESSERA_CLIENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_executable(tessera ${TESSERA_CLIENT_SOURCES})
target_include_directories(tessera PRIVATE src)
target_link_libraries(tessera PRIVATE tessera_renderer tessera_farm tessera_common CLI11::CLI11
  spdlog::spdlog nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})

# OpenImageIO lives in a module the client loads only for `tessera diff` of non-EXR images:
# linked into the client, every command would load its many libraries at start (see imageio/).
add_library(tessera-imageio MODULE imageio/imageio_module.cpp)
target_link_libraries(tessera-imageio PRIVATE OpenImageIO::OpenImageIO)
set_target_properties(tessera-imageio PROPERTIES PREFIX "lib" CXX_VISIBILITY_PRESET hidden
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
add_dependencies(tessera tessera-imageio)
