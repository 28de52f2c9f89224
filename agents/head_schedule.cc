#include "agents/head_schedule.h"

#include "agents/state_io.h"
#include "core/error.h"

namespace pbac::agents {

HeadSchedule::HeadSchedule(int num_heads, int posterior_sampling_rate, HeadResample mode,
                           int num_envs, uint64_t seed)
    : num_heads_(num_heads), posterior_sampling_rate_(posterior_sampling_rate), mode_(mode) {
  // The algorithms' configs declare and check these ranges (model.num_critics,
  // model.posterior_sampling_rate); here they are preconditions.
  PBAC_CHECK(num_heads >= 1 && posterior_sampling_rate >= 1,
             "HeadSchedule: {} heads, posterior sampling rate {}", num_heads,
             posterior_sampling_rate);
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

namespace {
// One env's schedule in a checkpoint (no padding: equal states give equal bytes).
struct EnvRecord {
  core::RngStream::State rng;
  int64_t interactions;
  int64_t head;
};
static_assert(sizeof(EnvRecord) == sizeof(core::RngStream::State) + 16);
}  // namespace

void HeadSchedule::SaveState(core::CheckpointWriter& w, std::string_view prefix) const {
  std::vector<EnvRecord> records;
  for (const EnvState& e : envs_) records.push_back({e.rng.state(), e.interactions, e.head});
  w.AddCopy(SectionName(prefix, "envs"), std::as_bytes(std::span<const EnvRecord>(records)));
}

void HeadSchedule::LoadState(const core::CheckpointReader& r, std::string_view prefix) {
  std::vector<EnvRecord> records(envs_.size());
  const std::string name = SectionName(prefix, "envs");
  core::ReadArray(r, name, std::span<EnvRecord>(records));
  for (const EnvRecord& e : records) {
    if (e.head < 0 || e.head >= num_heads_ || e.interactions < 0) {
      core::Fail(core::ErrorKind::kInputData, "checkpoint {}: section '{}' holds head {} of {}",
                 r.path().string(), name, e.head, num_heads_);
    }
  }
  for (size_t i = 0; i < envs_.size(); ++i) {
    envs_[i].rng.set_state(records[i].rng);
    envs_[i].interactions = records[i].interactions;
    envs_[i].head = static_cast<int>(records[i].head);
  }
}

}  // namespace pbac::agents
