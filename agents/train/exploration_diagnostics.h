// The exploration diagnostics of a training run (issue #21), measured at every evaluation:
//   critic_std_probe  the critics' disagreement (agents/ensemble_spread.h) on a probe batch: the
//                     first batch-size transitions of the replay buffer, copied once,
//                     when the buffer first holds that many (NaN before);
//   critic_std_batch  the same on the last sampled training batch (NaN before the first update);
//   head_std_probe    the actor heads' disagreement on the probe observations (NaN with one
//                     head, or before the probe exists);
//   episodes, rewarded_episodes
//                     ended training episodes, and those with at least one step of reward >
//                     TaskSpec::rewarded_above (0, or -1 for Meta-World's success - 1; for the
//                     sparse tasks that is exactly when the sparse reward is paid: DMC's 0/1
//                     rewards, the delay variants' gated velocity, whose only other term is a
//                     non-positive control cost, and Meta-World's success steps);
//   coverage          visits of every training env step to the cells of a kCoverageCells x
//                     kCoverageCells grid over the task's 2-D projection (TaskSpec::coverage;
//                     values outside the ranges count in the edge cells), and how many cells
//                     were visited. Tasks without a projection report no coverage.
// Everything is a function of the run's seed: counts are integers, the spreads deterministic.
// Reading the networks changes no training result, so a run with diagnostics gives the same
// returns, losses and checkpoint sections of the agent as one without.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "agents/agent.h"
#include "agents/replay_buffer.h"
#include "core/checkpoint_file.h"
#include "core/parallel.h"
#include "vecenv/task.h"

namespace pbac::train {

inline constexpr int kCoverageCells = 50;  // per axis

struct CoverageCell {
  int x, y;        // cell indices, 0 at the axis minimum
  int64_t visits;  // since the start of the run
};

struct DiagnosticsRecord {
  int64_t global_step = 0;
  double critic_std_probe = 0, critic_std_batch = 0, head_std_probe = 0;
  int64_t episodes = 0, rewarded_episodes = 0;
  bool has_coverage = false;
  int64_t coverage_cells = 0;       // cells with at least one visit
  std::vector<CoverageCell> cells;  // the visited cells, in row-major order (y, then x)
  double rewarded_episode_share() const;  // NaN before the first episode ends
};

class ExplorationDiagnostics {
 public:
  // probe_rows: the agent's batch size (the rows its networks' buffers hold).
  ExplorationDiagnostics(const vecenv::TaskSpec& spec, int num_envs, int probe_rows);

  // The projection buffer VecEnv::Step fills (num_envs x 2), or null without a projection.
  float* projection_buffer();
  // After every training step: counts the step's cells and rewards, and the ended episodes.
  void OnStep(std::span<const float> reward, std::span<const uint8_t> terminated,
              std::span<const uint8_t> truncated);
  // At an evaluation: copies the probe once the replay holds enough rows, then measures.
  // `last_batch` is null before the first update.
  DiagnosticsRecord Measure(core::ThreadPool& pool, int64_t global_step, agents::Agent& agent,
                            const agents::ReplayBuffer& replay,
                            const agents::SampledBatch* last_batch);

  // Checkpoint sections prefix.{counts, visits, episode_rewarded, probe_obs, probe_actions}.
  void SaveState(core::CheckpointWriter& w, std::string_view prefix) const;
  void LoadState(const core::CheckpointReader& r, std::string_view prefix);

 private:
  int Cell(const vecenv::CoverageAxis& axis, float value) const;

  vecenv::CoverageProjection projection_;
  int num_envs_, obs_dim_, act_dim_, probe_rows_;
  float rewarded_above_;  // TaskSpec::rewarded_above, compared with the float rewards
  std::vector<float> projection_xy_;          // num_envs x 2
  std::vector<int64_t> visits_;               // kCoverageCells² (empty without a projection)
  std::vector<uint8_t> episode_rewarded_;     // per env: the current episode was paid
  struct Counts {                              // no padding: equal states, equal bytes
    int64_t episodes, rewarded_episodes, probe_rows;
  } counts_{0, 0, 0};
  std::vector<float> probe_obs_, probe_actions_;  // probe_rows rows each
};

}  // namespace pbac::train
