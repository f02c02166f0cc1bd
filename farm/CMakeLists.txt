# What every farm program shares beside the protocol (no Embree): the coordinator's address
# and state names, the content-addressed blob directory, token and TLS channels.
add_library(tessera_farm STATIC src/common.cpp src/blob_dir.cpp src/security.cpp src/json.cpp src/utf8.cpp
  src/reference.cpp)
target_include_directories(tessera_farm PUBLIC include)
target_link_libraries(tessera_farm PUBLIC tessera_proto tessera_common spdlog::spdlog
  nlohmann_json::nlohmann_json)

# The Prometheus scrape endpoint of the worker and the coordinator, apart so that the client
# does not load cpp-httplib.
add_library(tessera_farm_metrics STATIC src/metrics_server.cpp)
target_include_directories(tessera_farm_metrics PUBLIC include)
target_link_libraries(tessera_farm_metrics PUBLIC tessera_common Threads::Threads
  PRIVATE PkgConfig::HTTPLIB)
