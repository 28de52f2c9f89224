// REDQ, randomized ensembled double Q-learning (algorithms.md §4): the SAC engine (agents/sac.h)
// with N = 10 critics, the target's min over M = 2 distinct critics drawn per update (the same
// pair for the whole batch), the actor objective the mean over all N critics, one actor and α
// step per policy_delay = 20 updates, and G = 20 updates per env step by default: the faithful
// REDQ, one actor step per env step.
//
// ObjectRL's REDQ (whose default of 1 update per step makes policy_delay only delay the actor):
//   --training.updates_per_step 1
// ADR's REDQ: --model.subset_draw with_replacement --model.actor_reduce min
//   --model.policy_delay 1
#pragma once

#include "agents/sac.h"

namespace pbac::agents {

struct RedqConfig : SacConfig {
  RedqConfig() {
    algorithm = "redq";
    num_critics = 10;
    target_subset = 2;
    actor_reduce = CriticReduce::kMean;
    policy_delay = 20;
  }
};

// Same keys as SAC (RegisterSettings(core::Settings&, SacConfig&)), other defaults; and G = 20.
inline TrainingDefaults DefaultsFor(const RedqConfig&) { return {.updates_per_step = 20.0}; }

}  // namespace pbac::agents
