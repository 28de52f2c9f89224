// The network settings every agent shares (algorithms.md §1.1): depth, width, activation, norm.
#pragma once

#include "kernels/ensemble_mlp.h"

namespace pbac::agents {

struct NetworkConfig {
  int hidden_dim = 256;
  int num_layers = 3;
  kernels::Activation activation = kernels::Activation::kCrelu;
  bool layer_norm = true;

  // Its keys and ranges: RegisterNetworkKeys (agents/common.h).
  kernels::EnsembleMlpShape Shape(int members, int in_dim, int out_dim) const {
    return {.num_members = members, .in_dim = in_dim, .hidden_dim = hidden_dim,
            .num_layers = num_layers, .out_dim = out_dim, .activation = activation,
            .layer_norm = layer_norm};
  }
};

// ObjectRL's networks (its SAC, REDQ, DRND and TD3): relu without LayerNorm, 3 x 256.
inline NetworkConfig ReluNetwork() {
  return {.hidden_dim = 256, .num_layers = 3, .activation = kernels::Activation::kRelu,
          .layer_norm = false};
}

}  // namespace pbac::agents
