// Adam (torch.optim.Adam semantics) and Polyak averaging over packed float parameter arrays.
//
//   kernels::AdamConfig config;                              // lr 3e-4, β (0.9, 0.999), eps 1e-8
//   kernels::AdamState state = kernels::MakeAdamState(params.size());
//   kernels::AdamStep(config, state, params, grads, pool);   // one fused pass
//   kernels::PolyakUpdate(0.005, online, target, pool);      // target ← (1−τ) target + τ online
//
// Contract:
// - params, grads, state.m, state.v have one length n; online and target have one length.
//   Nothing may alias except as in-place (params/m/v are updated in place). No allocation.
// - AdamStep is torch.optim.Adam's single-tensor step (no weight decay, amsgrad off):
//     t ← t + 1;  m ← β1 m + (1−β1) g;  v ← β2 v + (1−β2) g²;
//     p ← p − (lr / (1−β1^t)) · m / (sqrt(v) / sqrt(1−β2^t) + eps)
//   The per-step scalars (bias corrections, step size) are computed in double like Python does,
//   then rounded to float; the per-element arithmetic is float, as in torch.
// - Polyak: target ← (1−τ)·target + τ·online, with 1−τ computed in double and rounded.
// - Dispatch: the vector path of core::ActiveIsa() (kernels/simd/optimizers_simd.inc, AVX2 or
//   AVX-512), the scalar loop on kScalar. The vector paths use FMA for the moment updates and
//   Polyak (so they may differ from the scalar path by an ulp) and give the same bytes as each
//   other; every element takes the same instructions wherever it sits (body or masked last
//   block), so results never depend on n, alignment or chunking.
// - Pool overloads split [0, n) into fixed chunks; elementwise, so byte-identical to the
//   pool-less call for any thread count.
// - AdamState is plain data for checkpoints.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "core/cpu_features.h"
#include "core/parallel.h"

namespace pbac::kernels {

struct AdamConfig {
  double lr = 3e-4;
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
};

struct AdamState {
  std::vector<float> m;  // first moment, one per parameter
  std::vector<float> v;  // second moment
  int64_t step = 0;      // steps taken (torch's state["step"])
};

// Zero moments, step 0.
AdamState MakeAdamState(int64_t num_params);

// The float scalars of one step (t = the step being taken, >= 1).
struct AdamCoefficients {
  float beta1 = 0.0f;
  float one_minus_beta1 = 0.0f;
  float beta2 = 0.0f;
  float one_minus_beta2 = 0.0f;
  float step_size = 0.0f;              // lr / (1 − β1^t)
  float bias_correction2_sqrt = 0.0f;  // sqrt(1 − β2^t)
  float eps = 0.0f;
};
AdamCoefficients MakeAdamCoefficients(const AdamConfig& config, int64_t step);

// One Adam step: increments state.step, then updates m, v and params.
void AdamStep(const AdamConfig& config, AdamState& state, std::span<float> params,
              std::span<const float> grads);
void AdamStep(const AdamConfig& config, AdamState& state, std::span<float> params,
              std::span<const float> grads, core::ThreadPool& pool);

void PolyakUpdate(double tau, std::span<const float> online, std::span<float> target);
void PolyakUpdate(double tau, std::span<const float> online, std::span<float> target,
                  core::ThreadPool& pool);

// Explicit-ISA element passes (for tests and benchmarks; the ISA must be supported by the CPU
// and the build, else this throws). n elements starting at the given pointers.
void AdamUpdate(core::Isa isa, const AdamCoefficients& c, float* params, const float* grads,
                float* m, float* v, int64_t n);
void PolyakUpdate(core::Isa isa, float tau, float one_minus_tau, const float* online,
                  float* target, int64_t n);
// True when AdamUpdate/PolyakUpdate accept this ISA (CPU and build both support it).
bool OptimizerIsaAvailable(core::Isa isa);

}  // namespace pbac::kernels
