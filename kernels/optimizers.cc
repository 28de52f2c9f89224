#include "kernels/optimizers.h"

#include <cmath>

#include "core/error.h"
#include "kernels/internal/optimizers_impl.h"

namespace pbac::kernels {
namespace {

// Elements per ParallelFor chunk (128 KiB of each array). Elementwise: affects speed only.
constexpr int64_t kChunk = int64_t{1} << 15;

void AdamUpdateScalar(const AdamCoefficients& c, float* params, const float* grads, float* m,
                      float* v, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    const float g = grads[i];
    const float mi = c.beta1 * m[i] + c.one_minus_beta1 * g;
    const float vi = c.beta2 * v[i] + (c.one_minus_beta2 * g) * g;
    const float denom = std::sqrt(vi) / c.bias_correction2_sqrt + c.eps;
    params[i] = params[i] - (c.step_size * mi) / denom;
    m[i] = mi;
    v[i] = vi;
  }
}

void PolyakUpdateScalar(float tau, float one_minus_tau, const float* online, float* target,
                        int64_t n) {
  for (int64_t i = 0; i < n; ++i) target[i] = one_minus_tau * target[i] + tau * online[i];
}

using AdamPass = void (*)(const AdamCoefficients&, float*, const float*, float*, float*, int64_t);
using PolyakPass = void (*)(float, float, const float*, float*, int64_t);
struct Passes {
  AdamPass adam;
  PolyakPass polyak;
};

// The element passes of `isa`, which must be available (OptimizerIsaAvailable).
Passes PassesFor(core::Isa isa) {
  switch (isa) {
#ifdef PBAC_HAVE_AVX512
    case core::Isa::kAvx512: return {&internal::avx512::AdamUpdate, &internal::avx512::PolyakUpdate};
#endif
#ifdef PBAC_HAVE_AVX2
    case core::Isa::kAvx2Fma: return {&internal::avx2::AdamUpdate, &internal::avx2::PolyakUpdate};
#endif
    default: return {&AdamUpdateScalar, &PolyakUpdateScalar};
  }
}

const Passes& ActivePasses() {
  static const Passes passes = PassesFor(core::ActiveIsa());
  return passes;
}

void AdamUpdateDispatch(const AdamCoefficients& c, float* params, const float* grads, float* m,
                        float* v, int64_t n) {
  ActivePasses().adam(c, params, grads, m, v, n);
}

void PolyakUpdateDispatch(float tau, float one_minus_tau, const float* online, float* target,
                          int64_t n) {
  ActivePasses().polyak(tau, one_minus_tau, online, target, n);
}

// Validates sizes, advances the step and returns this step's scalars.
AdamCoefficients BeginAdamStep(const AdamConfig& config, AdamState& state,
                               std::span<float> params, std::span<const float> grads) {
  PBAC_CHECK(grads.size() == params.size() && state.m.size() == params.size() &&
                 state.v.size() == params.size(),
             "AdamStep: {} params, {} grads, {} m, {} v", params.size(), grads.size(),
             state.m.size(), state.v.size());
  ++state.step;
  return MakeAdamCoefficients(config, state.step);
}

void CheckIsa(core::Isa isa) {
  PBAC_CHECK(OptimizerIsaAvailable(isa), "optimizer ISA {} is not available",
             core::IsaName(isa));
}

}  // namespace

AdamState MakeAdamState(int64_t num_params) {
  PBAC_CHECK(num_params >= 0, "MakeAdamState: {} parameters", num_params);
  AdamState state;
  state.m.assign(static_cast<size_t>(num_params), 0.0f);
  state.v.assign(static_cast<size_t>(num_params), 0.0f);
  state.step = 0;
  return state;
}

AdamCoefficients MakeAdamCoefficients(const AdamConfig& config, int64_t step) {
  PBAC_CHECK(step >= 1, "Adam step {} < 1", step);
  const double t = static_cast<double>(step);
  const double bias_correction1 = 1.0 - std::pow(config.beta1, t);
  const double bias_correction2 = 1.0 - std::pow(config.beta2, t);
  AdamCoefficients c;
  c.beta1 = static_cast<float>(config.beta1);
  c.one_minus_beta1 = static_cast<float>(1.0 - config.beta1);
  c.beta2 = static_cast<float>(config.beta2);
  c.one_minus_beta2 = static_cast<float>(1.0 - config.beta2);
  c.step_size = static_cast<float>(config.lr / bias_correction1);
  c.bias_correction2_sqrt = static_cast<float>(std::sqrt(bias_correction2));
  c.eps = static_cast<float>(config.eps);
  return c;
}

void AdamStep(const AdamConfig& config, AdamState& state, std::span<float> params,
              std::span<const float> grads) {
  const AdamCoefficients c = BeginAdamStep(config, state, params, grads);
  AdamUpdateDispatch(c, params.data(), grads.data(), state.m.data(), state.v.data(),
                     static_cast<int64_t>(params.size()));
}

void AdamStep(const AdamConfig& config, AdamState& state, std::span<float> params,
              std::span<const float> grads, core::ThreadPool& pool) {
  const AdamCoefficients c = BeginAdamStep(config, state, params, grads);
  float* p = params.data();
  const float* g = grads.data();
  float* m = state.m.data();
  float* v = state.v.data();
  pool.ParallelFor(static_cast<int64_t>(params.size()), kChunk, [&](int64_t begin, int64_t end) {
    AdamUpdateDispatch(c, p + begin, g + begin, m + begin, v + begin, end - begin);
  });
}

void PolyakUpdate(double tau, std::span<const float> online, std::span<float> target) {
  PBAC_CHECK(online.size() == target.size(), "PolyakUpdate: {} online, {} target", online.size(),
             target.size());
  PolyakUpdateDispatch(static_cast<float>(tau), static_cast<float>(1.0 - tau), online.data(),
                       target.data(), static_cast<int64_t>(target.size()));
}

void PolyakUpdate(double tau, std::span<const float> online, std::span<float> target,
                  core::ThreadPool& pool) {
  PBAC_CHECK(online.size() == target.size(), "PolyakUpdate: {} online, {} target", online.size(),
             target.size());
  const float t = static_cast<float>(tau);
  const float omt = static_cast<float>(1.0 - tau);
  const float* o = online.data();
  float* x = target.data();
  pool.ParallelFor(static_cast<int64_t>(target.size()), kChunk, [&](int64_t begin, int64_t end) {
    PolyakUpdateDispatch(t, omt, o + begin, x + begin, end - begin);
  });
}

bool OptimizerIsaAvailable(core::Isa isa) {
  switch (isa) {
    case core::Isa::kScalar: return true;
    case core::Isa::kAvx2Fma:
#ifdef PBAC_HAVE_AVX2
      return core::CpuSupports(core::Isa::kAvx2Fma);
#else
      return false;
#endif
    case core::Isa::kAvx512:
#ifdef PBAC_HAVE_AVX512
      return core::CpuSupports(core::Isa::kAvx512);
#else
      return false;
#endif
  }
  return false;
}

void AdamUpdate(core::Isa isa, const AdamCoefficients& c, float* params, const float* grads,
                float* m, float* v, int64_t n) {
  CheckIsa(isa);
  PassesFor(isa).adam(c, params, grads, m, v, n);
}

void PolyakUpdate(core::Isa isa, float tau, float one_minus_tau, const float* online,
                  float* target, int64_t n) {
  CheckIsa(isa);
  PassesFor(isa).polyak(tau, one_minus_tau, online, target, n);
}

}  // namespace pbac::kernels
