// The phases of one agent update, as pbac-bench and timing.jsonl report them. Every agent times
// its Update with these (through an optional core::PhaseTimer), so that phase tables of
// different algorithms line up.
#pragma once

#include <array>

namespace pbac::agents {

enum UpdatePhase : int {
  kPhaseTarget,          // next actions and target networks: the Bellman target y
  kPhaseCriticForward,   // online critics at (s, a)
  kPhaseCriticLoss,      // the critic loss and dL/dq (PAC-Bayes loss with masks for PBAC)
  kPhaseCriticBackward,  // critic parameter gradients
  kPhaseActor,           // actor forward, critics at the actor's actions, dQ/da, actor backward, α loss
  kPhaseOptimizers,      // every Adam step (critics, actor, α)
  kPhasePolyak,          // target networks
  kPhaseAuxiliary,       // networks besides actor and critics (DRND's predictor step)
  kNumUpdatePhases
};

inline constexpr std::array<const char*, kNumUpdatePhases> kUpdatePhaseNames = {
    "target",    "critic_forward", "critic_loss", "critic_backward",
    "actor",     "optimizers",     "polyak",      "auxiliary"};

}  // namespace pbac::agents
