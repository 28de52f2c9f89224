#include "bench/update_floor.h"

#include "agents/update_phases.h"
#include "core/rng.h"

namespace pbac::bench {

PbacUpdateFloor::PbacUpdateFloor(const agents::PbacConfig& config, int obs_dim, int act_dim)
    : act_dim_(act_dim),
      critic_(config.critic_network.Shape(config.num_critics, obs_dim + act_dim, 1),
              config.batch_size),
      actor_(config.actor_network.Shape(1, obs_dim, config.num_critics * 2 * act_dim),
             config.batch_size) {}

void PbacUpdateFloor::Run(core::ThreadPool& pool, core::PhaseTimer* timer) {
  using core::PhaseTimer;
  PhaseTimer::Switch(timer, agents::kPhaseTarget);
  actor_.Forward(pool);   // a' at s'
  critic_.Forward(pool);  // target critics
  PhaseTimer::Switch(timer, agents::kPhaseCriticForward);
  critic_.Forward(pool);  // online critics
  PhaseTimer::Switch(timer, agents::kPhaseCriticBackward);
  critic_.BackwardParams(pool);
  PhaseTimer::Switch(timer, agents::kPhaseActor);
  actor_.Forward(pool);   // ã at s
  critic_.Forward(pool);  // Q_k(s, ã_k)
  critic_.BackwardToInput(pool, act_dim_);
  actor_.BackwardParams(pool);
  PhaseTimer::Stop(timer);
}

double PbacUpdateFloor::Flops() const {
  return 2 * actor_.ForwardFlops() + actor_.BackwardParamsFlops() + 3 * critic_.ForwardFlops() +
         critic_.BackwardParamsFlops() + critic_.BackwardToInputFlops(act_dim_);
}

void FillRandomBatch(agents::SampledBatch& batch, uint64_t seed) {
  core::RngStream rng(seed, core::StreamPurpose::kTest, 0);
  for (float& v : batch.obs) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : batch.next_obs) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : batch.action) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : batch.reward) v = static_cast<float>(rng.Uniform(-1, 1));
  for (auto& d : batch.terminated) d = rng.Bernoulli(0.02);
}

}  // namespace pbac::bench
