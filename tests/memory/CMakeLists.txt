# What the loader leaves behind and allocates on the way (label `unit`): its own executable
# because it replaces the global operator new to count heap bytes, which must not reach the
# other unit tests. Byte counts of the allocator are deterministic; RSS figures are not and
# belong to bench/farm/farm_bench.py --memory-only.
add_executable(tessera_memory_tests mesh_memory_test.cpp)
target_include_directories(tessera_memory_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit)
target_link_libraries(tessera_memory_tests PRIVATE tessera_renderer tessera_common GTest::gtest_main)
tessera_gtests(tessera_memory_tests unit)
