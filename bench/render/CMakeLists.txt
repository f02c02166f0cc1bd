# Render throughput (samples per second) on Tessera's Cornell box; not a ctest.
# Run: build/bin/tessera_bench_render   (see render_bench.cpp)
add_executable(tessera_bench_render render_bench.cpp)
target_link_libraries(tessera_bench_render PRIVATE tessera_renderer tessera_common benchmark::benchmark)
target_compile_definitions(tessera_bench_render PRIVATE
  TESSERA_SCENES_DIR="${PROJECT_SOURCE_DIR}/scenes")
