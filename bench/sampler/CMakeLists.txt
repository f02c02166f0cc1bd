# The samplers' cost: their batched draw per Highway target, and CPU per sample of whole
# renders with sobol and zsobol over independent; not a ctest.
# Run: build/bin/tessera_bench_sampler [--check 1.10]   (see sampler_bench.cpp)
add_executable(tessera_bench_sampler sampler_bench.cpp)
target_link_libraries(tessera_bench_sampler PRIVATE tessera_renderer tessera_common hwy::hwy)
target_compile_definitions(tessera_bench_sampler PRIVATE
  TESSERA_SCENES_DIR="${PROJECT_SOURCE_DIR}/scenes")
