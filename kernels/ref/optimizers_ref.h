// Scalar reference for Adam and Polyak (kernels/optimizers.h): the test oracle.
//
//   kernels::ref::AdamStep(config, state, params, grads);
//
// torch.optim.Adam's single-tensor step written out directly, float per element, the same
// operation order as the documented formula; scalars computed here independently, in double.
#pragma once

#include <span>

#include "kernels/optimizers.h"

namespace pbac::kernels::ref {

void AdamStep(const AdamConfig& config, AdamState& state, std::span<float> params,
              std::span<const float> grads);

void PolyakUpdate(double tau, std::span<const float> online, std::span<float> target);

}  // namespace pbac::kernels::ref
