# google-benchmark micro-benchmarks (`make bench`). pbac-bench, the user-facing profiler, comes
# with the trainer.
add_executable(pbac_micro_bench vecenv_bench.cc kernels_bench.cc agents_bench.cc
               gemm_floor_avx2.cc)
# The GEMM floor uses Eigen: same ISA flags as the kernels' Eigen code.
pbac_avx2_sources(gemm_floor_avx2.cc)
target_link_libraries(pbac_micro_bench PRIVATE pbac::vecenv pbac::agents pbac::kernels
                      Eigen3::Eigen benchmark::benchmark benchmark::benchmark_main)
pbac_set_warnings(pbac_micro_bench)
