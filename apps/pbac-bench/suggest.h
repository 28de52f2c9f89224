// `pbac-bench suggest`: settings that fit a wall-clock budget, from numbers measured here.
//
// Measures VecEnv steps/s for num_envs in {1, 4, 16} and PBAC updates/s for K in {2, 5, 10}
// (batch and width as given, default 256) at each candidate thread count, then predicts the
// wall time of a run of N env steps as N / env_steps_per_s + N x updates_per_step /
// updates_per_s for updates_per_step in {1, 0.5, 0.25}, and recommends the largest K (the paper's
// 10 at most), then the most updates per step, then the fastest num_envs and threads (the fewest
// envs and threads within 2 % of the fastest), that fit.
// The prediction leaves out acting, the replay buffer and evaluation (`pbac-bench train`
// measures those). A budget that is not a finite number > 0, or that even the fastest measured
// setting exceeds, is refused with core::Error(kUsage) giving the fastest prediction.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "bench/measure.h"

namespace pbac::app {

struct SuggestArgs {
  std::string env;
  double budget_hours = 0;
  int64_t steps = 0;
  int batch_size = 256;
  int width = 256;
  std::vector<int> threads;  // empty: 1, 2, 4, ... up to the hardware threads
  bench::MeasureOptions measure{.repetitions = 3, .min_time_s = 0.2, .warmup_s = 0.1};
  bool json = false;
};

int RunSuggest(const SuggestArgs& args);

}  // namespace pbac::app
