# google-benchmark micro-benchmarks (`make bench`). pbac-bench, the user-facing profiler, comes
# with the trainer.
add_executable(pbac_micro_bench vecenv_bench.cc kernels_bench.cc)
# kernels_bench.cc uses Eigen for the GEMM floor: same ISA flags as the kernels' Eigen code.
pbac_avx2_sources(kernels_bench.cc)
target_link_libraries(pbac_micro_bench PRIVATE pbac::vecenv pbac::kernels Eigen3::Eigen
                      benchmark::benchmark benchmark::benchmark_main)
pbac_set_warnings(pbac_micro_bench)
