// The settings every actor-critic algorithm's config shares, one struct per concern, so that a
// config names them once by deriving from them (struct Td3Config : ActorCriticLearning { ... }).
// Their keys are registered by RegisterActorCriticKeys and RegisterEntropyKeys (common.h).
#pragma once

#include <optional>

namespace pbac::agents {

// Discounting, target smoothing and the two Adam learning rates.
struct ActorCriticLearning {
  double gamma = 0.99;
  double tau = 0.005;  // Polyak rate of the target networks
  double actor_lr = 3e-4;
  double critic_lr = 3e-4;
};

// A learned entropy temperature α (the soft actors').
struct EntropyTuning {
  double alpha_lr = 3e-4;
  double init_alpha = 1.0;
  std::optional<double> target_entropy;  // default −act_dim
};

}  // namespace pbac::agents
