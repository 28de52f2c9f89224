#include "agents/entropy_temperature.h"

#include <cmath>

#include "agents/state_io.h"
#include "kernels/squashed_gaussian.h"

namespace pbac::agents {

EntropyTemperature::EntropyTemperature(const EntropyTemperatureConfig& config,
                                       double target_entropy)
    : config_(config),
      target_entropy_(target_entropy),
      log_alpha_{static_cast<float>(std::log(config.init_alpha))},
      adam_(kernels::MakeAdamState(1)) {}

double EntropyTemperature::alpha() const { return std::exp(double{log_alpha_[0]}); }

double EntropyTemperature::Step(std::span<const float> log_pi) {
  if (!config_.learn) return 0.0;
  const kernels::AlphaLossResult r = kernels::AlphaLoss(log_alpha_[0], log_pi, target_entropy_);
  const float grad = static_cast<float>(r.d_log_alpha);
  kernels::AdamStep({.lr = config_.lr}, adam_, log_alpha_, {&grad, 1});
  return r.loss;
}

void EntropyTemperature::SaveState(core::CheckpointWriter& w, std::string_view prefix) const {
  core::AddArray(w, prefix, std::span<const float>(log_alpha_));
  SaveAdam(w, prefix, adam_);
}

void EntropyTemperature::LoadState(const core::CheckpointReader& r, std::string_view prefix) {
  core::ReadArray(r, prefix, std::span<float>(log_alpha_));
  LoadAdam(r, prefix, adam_);
}

}  // namespace pbac::agents
