// The GEMM-only floor of one agent update (performance.md §5.3, minimal variant): exactly the
// matrix products the agent lists (agents::Agent::UpdateGemms) through kernels::Gemm (bench::GemmFloor),
// on the same shapes and row counts, in the same order. PBAC's, for example:
//   target:          actor fwd (s'), K target-critic fwd
//   critic_forward:  K critic fwd
//   critic_backward: K critic bwd (parameters)
//   actor:           actor fwd (s), K critic fwd, K critic bwd to the action, actor bwd
// With a timer (of agents::kUpdatePhaseNames) each pass is timed under its phase, so the
// floor's phases line up with the update's. Used by pbac_micro_bench and `pbac-bench update`.
#pragma once

#include <memory>
#include <vector>

#include "agents/agent.h"
#include "agents/replay_buffer.h"
#include "bench/gemm_floor.h"
#include "core/parallel.h"
#include "core/phase_timer.h"

namespace pbac::bench {

class UpdateFloor {
 public:
  explicit UpdateFloor(std::vector<agents::GemmPass> passes);
  void Run(core::ThreadPool& pool, core::PhaseTimer* timer = nullptr);
  // GEMM flops of one Run, on average (a pass with every = k runs in one Run of k).
  double Flops() const;

 private:
  std::vector<agents::GemmPass> passes_;
  int64_t runs_ = 0;
  // One floor per distinct (shape, rows), shared by the passes on it, as the agent reuses one
  // network's parameters for its passes.
  std::vector<std::shared_ptr<GemmFloor>> floors_, floors_of_pass_;
};

// A synthetic replay batch: obs, next obs, actions and rewards uniform in [-1, 1], 2 % terminal,
// insertion masks Bernoulli(0.5) (stream (seed, kTest, 0)). Updates on it cost what updates on real data cost.
void FillRandomBatch(agents::SampledBatch& batch, uint64_t seed = 1);

}  // namespace pbac::bench
