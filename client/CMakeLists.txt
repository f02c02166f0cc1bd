add_executable(tessera
  src/main.cpp
  src/progress.cpp
  src/cmd_render.cpp
  src/cmd_diff.cpp
)
target_include_directories(tessera PRIVATE src)
target_link_libraries(tessera PRIVATE tessera_renderer tessera_common CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)
