// The learned entropy temperature α of the soft actors (algorithms.md §2.5, §3): one global
// log α (Adam, its own learning rate), α = exp(log α), target entropy H̄.
//
//   agents::EntropyTemperature temperature({.init_alpha = 1.0, .lr = 3e-4, .learn = true},
//                                          /*target_entropy=*/-act_dim);
//   double a = temperature.alpha();                  // detached in every other loss
//   double loss = temperature.Step(log_pi);          // L_α = −mean[α (log π + H̄)], one Adam step
//
// The log-probs come from the actor-loss forward pass, before the actor step, detached.
#pragma once

#include <span>
#include <string_view>
#include <vector>

#include "core/checkpoint_file.h"
#include "kernels/optimizers.h"

namespace pbac::agents {

struct EntropyTemperatureConfig {
  double init_alpha = 1.0;
  double lr = 3e-4;
  bool learn = true;  // false: α stays init_alpha
};

class EntropyTemperature {
 public:
  EntropyTemperature(const EntropyTemperatureConfig& config, double target_entropy);

  double alpha() const;
  double target_entropy() const { return target_entropy_; }
  // L_α over `log_pi` with one Adam step on log α when learning; 0 (and no step) otherwise.
  double Step(std::span<const float> log_pi);

  std::span<float> log_alpha() { return log_alpha_; }
  std::span<const float> log_alpha() const { return log_alpha_; }

  // Sections `prefix` (log α) and prefix.adam.*.
  void SaveState(core::CheckpointWriter& w, std::string_view prefix) const;
  void LoadState(const core::CheckpointReader& r, std::string_view prefix);

 private:
  EntropyTemperatureConfig config_;
  double target_entropy_;
  std::vector<float> log_alpha_;
  kernels::AdamState adam_;
};

}  // namespace pbac::agents
