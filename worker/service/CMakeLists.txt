# tessera-worker: pulls units from a coordinator and renders them with the renderer library.
# The metrics endpoint uses Debian's cpp-httplib, a compiled library with its own compile
# definitions (TLS, compression), hence pkg-config rather than the bare header.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
add_executable(tessera-worker src/main.cpp src/worker.cpp src/metrics.cpp)
target_include_directories(tessera-worker PRIVATE src)
target_link_libraries(tessera-worker PRIVATE tessera_renderer tessera_farm_common CLI11::CLI11
  spdlog::spdlog TBB::tbb Threads::Threads PkgConfig::CPP_HTTPLIB)
