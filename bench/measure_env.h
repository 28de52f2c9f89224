// `pbac-bench env`: VecEnv steps/s and the ratio to the raw physics loop (bench::RawPhysicsLoop)
// on the same model, states, actions, pool and chunking, side by side in one run.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "bench/measure.h"

namespace pbac::bench {

struct EnvRequest {
  std::string env = "hopper";
  int num_envs = 16;
  int threads = 1;
};

// One point of the JSON schema (README.md, pbac-bench): bench "env", env_steps_per_s,
// raw_steps_per_s, ratio_to_raw (median raw time / median VecEnv time per step; null with
// ratio_to_raw_note for tasks without a MuJoCo model), phases {vecenv_step, raw_step} in ms per
// VecEnv::Step of all envs, and the machine block. Throws core::Error(kUsage) for a bad request.
nlohmann::json MeasureEnv(const EnvRequest& request, const MeasureOptions& options);

}  // namespace pbac::bench
