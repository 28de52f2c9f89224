#include "agents/head_schedule.h"

#include "core/config.h"

namespace pbac::agents {

HeadSchedule::HeadSchedule(int num_heads, int posterior_sampling_rate, HeadResample mode,
                           int num_envs, uint64_t seed)
    : num_heads_(num_heads), posterior_sampling_rate_(posterior_sampling_rate), mode_(mode) {
  core::RequireConfig(num_heads >= 1, "model.num_critics", num_heads, "an integer >= 1");
  core::RequireConfig(posterior_sampling_rate >= 1, "model.posterior_sampling_rate",
                      posterior_sampling_rate, "an integer >= 1");
  for (int i = 0; i < num_envs; ++i) {
    envs_.push_back({core::RngStream(seed, core::StreamPurpose::kHeadSchedule, i), 0, 0});
  }
}

int HeadSchedule::Next(int env, bool episode_start) {
  EnvState& s = envs_[env];
  const bool resample = mode_ == HeadResample::kEveryCall || episode_start ||
                        s.interactions % posterior_sampling_rate_ == 0;
  if (resample) s.head = static_cast<int>(s.rng.UniformInt(num_heads_));
  ++s.interactions;
  return s.head;
}

}  // namespace pbac::agents
