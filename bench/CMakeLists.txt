# google-benchmark micro-benchmarks (`make bench`). pbac-bench, the user-facing profiler, comes
# with the trainer.
add_executable(pbac_micro_bench vecenv_bench.cc)
target_link_libraries(pbac_micro_bench PRIVATE pbac::vecenv benchmark::benchmark
                      benchmark::benchmark_main)
pbac_set_warnings(pbac_micro_bench)
