#include "kernels/ref/optimizers_ref.h"

#include <cmath>

#include "core/error.h"

namespace pbac::kernels::ref {

void AdamStep(const AdamConfig& config, AdamState& state, std::span<float> params,
              std::span<const float> grads) {
  PBAC_CHECK(grads.size() == params.size() && state.m.size() == params.size() &&
                 state.v.size() == params.size(),
             "ref::AdamStep: sizes");
  state.step += 1;  // torch increments first
  const double t = static_cast<double>(state.step);
  const double bias_correction1 = 1.0 - std::pow(config.beta1, t);
  const double bias_correction2 = 1.0 - std::pow(config.beta2, t);
  const float step_size = static_cast<float>(config.lr / bias_correction1);
  const float bias_correction2_sqrt = static_cast<float>(std::sqrt(bias_correction2));
  const float beta1 = static_cast<float>(config.beta1);
  const float beta2 = static_cast<float>(config.beta2);
  const float one_minus_beta1 = static_cast<float>(1.0 - config.beta1);
  const float one_minus_beta2 = static_cast<float>(1.0 - config.beta2);
  const float eps = static_cast<float>(config.eps);
  for (size_t i = 0; i < params.size(); ++i) {
    const float g = grads[i];
    float& m = state.m[i];
    float& v = state.v[i];
    m = beta1 * m + one_minus_beta1 * g;
    v = beta2 * v + (one_minus_beta2 * g) * g;
    const float denom = std::sqrt(v) / bias_correction2_sqrt + eps;
    params[i] -= (step_size * m) / denom;
  }
}

void PolyakUpdate(double tau, std::span<const float> online, std::span<float> target) {
  PBAC_CHECK(online.size() == target.size(), "ref::PolyakUpdate: sizes");
  const float t = static_cast<float>(tau);
  const float one_minus_t = static_cast<float>(1.0 - tau);
  for (size_t i = 0; i < target.size(); ++i) {
    target[i] = one_minus_t * target[i] + t * online[i];
  }
}

}  // namespace pbac::kernels::ref
