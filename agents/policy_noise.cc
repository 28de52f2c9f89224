#include "agents/policy_noise.h"

#include "agents/state_io.h"
#include "core/error.h"

namespace pbac::agents {

PolicyNoise::PolicyNoise(uint64_t seed, int num_envs, int max_eval_rows) : seed_(seed) {
  for (int i = 0; i < num_envs; ++i) env_.emplace_back(seed, core::StreamPurpose::kPolicyNoise, i);
  eval_.resize(max_eval_rows, core::RngStream(seed, core::StreamPurpose::kEvalNoise, 0));
  BeginEvaluation(0);
}

void PolicyNoise::BeginEvaluation(uint64_t evaluation) {
  PBAC_CHECK(evaluation < (uint64_t{1} << 32), "evaluation index {} too large", evaluation);
  evaluation_ = evaluation;
  for (size_t r = 0; r < eval_.size(); ++r) {
    eval_[r] = core::RngStream(seed_, core::StreamPurpose::kEvalNoise, (evaluation << 32) | r);
  }
}

void PolicyNoise::SaveState(core::CheckpointWriter& w, std::string_view prefix) const {
  SaveStreams(w, SectionName(prefix, "act_noise"), env_);
  SaveStreams(w, SectionName(prefix, "eval_noise"), eval_);
  core::AddValue(w, SectionName(prefix, "evaluation"), evaluation_);
}

void PolicyNoise::LoadState(const core::CheckpointReader& r, std::string_view prefix) {
  LoadStreams(r, SectionName(prefix, "act_noise"), env_);
  BeginEvaluation(core::ReadValue<uint64_t>(r, SectionName(prefix, "evaluation")));
  LoadStreams(r, SectionName(prefix, "eval_noise"), eval_);
}

}  // namespace pbac::agents
