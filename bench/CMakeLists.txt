# pbac_bench_lib: the measurements behind pbac-bench (apps/pbac-bench), shared with the
# google-benchmark micro-benchmarks (`make bench`): the raw physics loop, the GEMM-only floor of
# an update, warm-up / repetitions / median-min-max, and the env and update measurements (the
# training one, which needs the trainer, is pbac-bench's own: apps/pbac-bench/measure_train.h).
add_library(pbac_bench_lib STATIC bench_agent.cc measure.cc measure_env.cc measure_update.cc
            raw_physics.cc update_floor.cc gemm_floor.cc fma_peak.cc thread_model.cc)
# The FMA loops of each ISA, in translation units of their own.
if(PBAC_ENABLE_AVX2)
  target_sources(pbac_bench_lib PRIVATE fma_peak_avx2.cc)
  pbac_avx2_sources(fma_peak_avx2.cc)
endif()
if(PBAC_ENABLE_AVX512)
  target_sources(pbac_bench_lib PRIVATE fma_peak_avx512.cc)
  pbac_avx512_sources(fma_peak_avx512.cc)
endif()
add_library(pbac::bench ALIAS pbac_bench_lib)
target_link_libraries(pbac_bench_lib PUBLIC pbac::provenance pbac::vecenv pbac::agents pbac::kernels
                      pbac::core nlohmann_json::nlohmann_json)
pbac_set_warnings(pbac_bench_lib)

if(PBAC_BUILD_BENCH)
  add_executable(pbac_micro_bench vecenv_bench.cc kernels_bench.cc agents_bench.cc)
  target_link_libraries(pbac_micro_bench PRIVATE pbac::bench
                        benchmark::benchmark benchmark::benchmark_main)
  pbac_set_warnings(pbac_micro_bench)
endif()
