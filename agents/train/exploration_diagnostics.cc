#include "agents/train/exploration_diagnostics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "agents/ensemble_spread.h"
#include "core/error.h"

namespace pbac::train {

double DiagnosticsRecord::rewarded_episode_share() const {
  return episodes > 0 ? static_cast<double>(rewarded_episodes) / static_cast<double>(episodes)
                      : std::numeric_limits<double>::quiet_NaN();
}

ExplorationDiagnostics::ExplorationDiagnostics(const vecenv::TaskSpec& spec, int num_envs,
                                               int probe_rows)
    : projection_(spec.coverage),
      num_envs_(num_envs),
      obs_dim_(spec.obs_dim),
      act_dim_(spec.act_dim),
      probe_rows_(probe_rows),
      rewarded_above_(static_cast<float>(spec.rewarded_above)),
      episode_rewarded_(num_envs, 0) {
  if (projection_.defined()) {
    projection_xy_.assign(static_cast<size_t>(num_envs) * 2, 0.0f);
    visits_.assign(static_cast<size_t>(kCoverageCells) * kCoverageCells, 0);
  }
}

float* ExplorationDiagnostics::projection_buffer() {
  return projection_xy_.empty() ? nullptr : projection_xy_.data();
}

int ExplorationDiagnostics::Cell(const vecenv::CoverageAxis& axis, float value) const {
  const double t = (static_cast<double>(value) - axis.min) / (axis.max - axis.min);
  return std::clamp(static_cast<int>(std::floor(t * kCoverageCells)), 0, kCoverageCells - 1);
}

void ExplorationDiagnostics::OnStep(std::span<const float> reward,
                                    std::span<const uint8_t> terminated,
                                    std::span<const uint8_t> truncated) {
  for (int i = 0; i < num_envs_; ++i) {
    if (!visits_.empty()) {
      const float x = projection_xy_[2 * i], y = projection_xy_[2 * i + 1];
      if (std::isfinite(x) && std::isfinite(y)) {  // NaN: a physics fault
        ++visits_[static_cast<size_t>(Cell(projection_.y, y)) * kCoverageCells +
                  Cell(projection_.x, x)];
      }
    }
    if (reward[i] > rewarded_above_) episode_rewarded_[i] = 1;
    if (terminated[i] || truncated[i]) {
      ++counts_.episodes;
      counts_.rewarded_episodes += episode_rewarded_[i];
      episode_rewarded_[i] = 0;
    }
  }
}

DiagnosticsRecord ExplorationDiagnostics::Measure(core::ThreadPool& pool, int64_t global_step,
                                                  agents::Agent& agent,
                                                  const agents::ReplayBuffer& replay,
                                                  const agents::SampledBatch* last_batch) {
  const int rows = probe_rows_, obs_dim = obs_dim_, act_dim = act_dim_;
  if (counts_.probe_rows == 0 && replay.size() >= rows) {
    probe_obs_.assign(replay.obs().begin(), replay.obs().begin() + int64_t{rows} * obs_dim);
    probe_actions_.assign(replay.action().begin(),
                          replay.action().begin() + int64_t{rows} * act_dim);
    counts_.probe_rows = rows;
  }
  DiagnosticsRecord record;
  record.global_step = global_step;
  record.critic_std_probe = record.critic_std_batch = record.head_std_probe =
      std::numeric_limits<double>::quiet_NaN();
  if (counts_.probe_rows > 0) {
    const agents::EnsembleSpread probe = agents::MeasureSpread(
        pool, agent, {probe_obs_.data(), rows, obs_dim}, {probe_actions_.data(), rows, act_dim});
    record.critic_std_probe = probe.critic_std;
    record.head_std_probe = probe.head_std;
  }
  if (last_batch != nullptr) {
    record.critic_std_batch =
        agents::MeasureSpread(pool, agent, last_batch->obs_view(), last_batch->action_view())
            .critic_std;
  }
  record.episodes = counts_.episodes;
  record.rewarded_episodes = counts_.rewarded_episodes;
  record.has_coverage = !visits_.empty();
  for (int y = 0; y < kCoverageCells && record.has_coverage; ++y) {
    for (int x = 0; x < kCoverageCells; ++x) {
      const int64_t v = visits_[static_cast<size_t>(y) * kCoverageCells + x];
      if (v > 0) record.cells.push_back({x, y, v});
    }
  }
  record.coverage_cells = static_cast<int64_t>(record.cells.size());
  return record;
}

void ExplorationDiagnostics::SaveState(core::CheckpointWriter& w, std::string_view prefix) const {
  const std::string p(prefix);
  core::AddValue(w, p + ".counts", counts_);
  core::AddArray(w, p + ".visits", std::span<const int64_t>(visits_));
  core::AddArray(w, p + ".episode_rewarded", std::span<const uint8_t>(episode_rewarded_));
  core::AddArray(w, p + ".probe_obs", std::span<const float>(probe_obs_));
  core::AddArray(w, p + ".probe_actions", std::span<const float>(probe_actions_));
}

void ExplorationDiagnostics::LoadState(const core::CheckpointReader& r, std::string_view prefix) {
  const std::string p(prefix);
  const auto counts = core::ReadValue<Counts>(r, p + ".counts");
  if (counts.episodes < 0 || counts.rewarded_episodes < 0 ||
      counts.rewarded_episodes > counts.episodes ||
      (counts.probe_rows != 0 && counts.probe_rows != probe_rows_)) {
    core::Fail(core::ErrorKind::kInputData,
               "checkpoint {}: its diagnostics counts ({} episodes, {} rewarded, {} probe rows) "
               "do not fit this run (a probe of 0 or {} rows)",
               r.path().string(), counts.episodes, counts.rewarded_episodes, counts.probe_rows,
               probe_rows_);
  }
  counts_ = counts;
  core::ReadArray(r, p + ".visits", std::span<int64_t>(visits_));
  core::ReadArray(r, p + ".episode_rewarded", std::span<uint8_t>(episode_rewarded_));
  probe_obs_.resize(static_cast<size_t>(counts.probe_rows) * obs_dim_);
  probe_actions_.resize(static_cast<size_t>(counts.probe_rows) * act_dim_);
  core::ReadArray(r, p + ".probe_obs", std::span<float>(probe_obs_));
  core::ReadArray(r, p + ".probe_actions", std::span<float>(probe_actions_));
}

}  // namespace pbac::train
