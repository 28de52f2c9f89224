// The GEMM-only floor of one PBAC update (performance.md §5.3, minimal variant): exactly the
// matrix products of one update through Eigen (bench::GemmFloor), on the same shapes:
//   target:          actor fwd (s'), K target-critic fwd
//   critic_forward:  K critic fwd
//   critic_backward: K critic bwd (parameters)
//   actor:           actor fwd (s), K critic fwd, K critic bwd to the action, actor bwd
// With a timer (of agents::kUpdatePhaseNames) each group is timed under that phase name, so the
// floor's phases line up with Pbac::Update's. Used by pbac_micro_bench and `pbac-bench update`.
#pragma once

#include "agents/pbac_config.h"
#include "agents/replay_buffer.h"
#include "bench/gemm_floor.h"
#include "core/parallel.h"
#include "core/phase_timer.h"

namespace pbac::bench {

class PbacUpdateFloor {
 public:
  PbacUpdateFloor(const agents::PbacConfig& config, int obs_dim, int act_dim);
  void Run(core::ThreadPool& pool, core::PhaseTimer* timer = nullptr);
  // GEMM flops of one Run.
  double Flops() const;

 private:
  int act_dim_;
  GemmFloor critic_, actor_;
};

// A synthetic replay batch: obs, next obs, actions and rewards uniform in [-1, 1], 2 % terminal
// (stream (seed, kTest, 0)). Updates on it cost what updates on real data cost.
void FillRandomBatch(agents::SampledBatch& batch, uint64_t seed = 1);

}  // namespace pbac::bench
