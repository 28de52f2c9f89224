# pbac-bench end to end: runs the binary on tiny settings and checks sweep.json / sweep.csv /
# sweep.png and the --json outputs.
pbac_add_test(pbac_bench_test SRCS pbac_bench_test.cc DEPS nlohmann_json::nlohmann_json
              LABELS bench TIMEOUT 120)
target_compile_definitions(pbac_bench_test PRIVATE PBAC_BENCH_BINARY="$<TARGET_FILE:pbac-bench>")
add_dependencies(pbac_bench_test pbac-bench)

# The raw physics baseline mirrors the VecEnv's states (the env benchmarks' fairness).
pbac_add_test(raw_physics_test SRCS raw_physics_test.cc DEPS pbac::bench LABELS bench)

# The thread-scaling model (pbac-bench update --model-threads) and the pool's trace behind it.
pbac_add_test(thread_model_test SRCS thread_model_test.cc DEPS pbac::bench LABELS bench)
