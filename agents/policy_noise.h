// The noise streams of acting: one per training env, (seed, kPolicyNoise, env), and one per
// evaluation row, (seed, kEvalNoise, (evaluation << 32) | row) for the evaluation last begun
// (0 before any). Keyed so that acting never depends on the thread count, and an evaluation
// never on earlier or abandoned ones (it can be rerun exactly after a resume).
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include "core/checkpoint_file.h"
#include "core/rng.h"

namespace pbac::agents {

class PolicyNoise {
 public:
  PolicyNoise(uint64_t seed, int num_envs, int max_eval_rows);

  core::RngStream& env(int i) { return env_[i]; }
  core::RngStream& eval(int row) { return eval_[row]; }
  void BeginEvaluation(uint64_t evaluation);

  // Sections prefix.act_noise, prefix.eval_noise and prefix.evaluation (the streams' key: a
  // load rebuilds them for that evaluation, then restores their positions).
  void SaveState(core::CheckpointWriter& w, std::string_view prefix) const;
  void LoadState(const core::CheckpointReader& r, std::string_view prefix);

 private:
  uint64_t seed_;
  uint64_t evaluation_ = 0;
  std::vector<core::RngStream> env_, eval_;
};

}  // namespace pbac::agents
