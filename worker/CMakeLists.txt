# tessera-worker: pulls units from a coordinator and renders them with the renderer library.
add_executable(tessera-worker src/main.cpp src/worker.cpp src/worker_scene.cpp src/worker_guide.cpp src/metrics.cpp
  src/host_facts.cpp)
target_include_directories(tessera-worker PRIVATE src)
target_link_libraries(tessera-worker PRIVATE tessera_renderer tessera_farm CLI11::CLI11
  absl::synchronization
  spdlog::spdlog TBB::tbb Threads::Threads tessera_farm_metrics)
# The unit logs (unit_log.h), apart: tests/worker builds them on their own.
target_sources(tessera-worker PRIVATE src/unit_log.cpp)
