// Posterior sampling of the acting head, one schedule per env (algorithms.md §2.6).
//
//   agents::HeadSchedule schedule(num_heads, /*psr=*/5, HeadResample::kPsrAndEpisode,
//                                 num_envs, seed);
//   int head = schedule.Next(env, /*episode_start=*/true);   // before each policy action
//
// kPsrAndEpisode (PAC / PBAC-paper): draw j ~ U{0..K-1} when the env starts an episode or when
// its interaction counter e is a multiple of psr; then e <- e + 1. e counts policy-driven steps
// of that env only and is not reset at episode boundaries. kEveryCall (ObjectRL's behaviour,
// whose counter never advances): a fresh head at every call.
// Env i draws from its own stream (seed, kHeadSchedule, i): independent of other envs and of
// the thread count. State is plain data for checkpoints.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include "core/checkpoint_file.h"
#include "core/rng.h"

namespace pbac::agents {

enum class HeadResample { kPsrAndEpisode, kEveryCall };

class HeadSchedule {
 public:
  HeadSchedule(int num_heads, int posterior_sampling_rate, HeadResample mode, int num_envs,
               uint64_t seed);

  // The head env `env` acts with now; advances that env's counter.
  int Next(int env, bool episode_start);
  int active_head(int env) const { return envs_[env].head; }
  int64_t interactions(int env) const { return envs_[env].interactions; }
  int num_envs() const { return static_cast<int>(envs_.size()); }

  // Checkpoint section prefix.envs: per env its stream state, interaction count and head.
  void SaveState(core::CheckpointWriter& w, std::string_view prefix) const;
  void LoadState(const core::CheckpointReader& r, std::string_view prefix);

 private:
  struct EnvState {
    core::RngStream rng;
    int64_t interactions = 0;  // e
    int head = 0;
  };
  int num_heads_;
  int posterior_sampling_rate_;
  HeadResample mode_;
  std::vector<EnvState> envs_;
};

}  // namespace pbac::agents
