// Independent double-precision references and helpers shared by the agent tests (pbac_test.cc,
// sac_test.cc, td3_test.cc, drnd_test.cc, bootdqnp_test.cc): synthetic replay batches, the
// squashed-Gaussian sample and log-prob of §1.2a written out, torch-style Adam, reference
// forwards and gradients of the ensemble MLP, Polyak, central finite differences and tolerances.
// Header-only; everything here is computed without the agents' own helpers.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <numbers>
#include <span>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "agents/agent.h"
#include "agents/replay_buffer.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "kernels/ensemble_mlp.h"
#include "kernels/optimizers.h"
#include "kernels/ref/ensemble_mlp_ref.h"

namespace pbac::agents::test {

using Vec = std::vector<double>;

// An algorithm's config with the batch size its agent is built for: AgentDims::batch_size, the
// trainer's training.batch_size, not a key of the algorithm; the tests keep the two together.
template <typename Config, int kDefaultBatch>
struct WithBatch : Config {
  int batch_size = kDefaultBatch;
};

// The dimensions of an agent for `config` (its batch size) and these envs.
template <typename Config, int kDefaultBatch>
AgentDims DimsFor(const WithBatch<Config, kDefaultBatch>& config, int obs_dim, int act_dim,
                  int num_envs, int max_eval_batch, uint64_t seed) {
  return {.obs_dim = obs_dim, .act_dim = act_dim, .num_envs = num_envs,
          .max_eval_batch = max_eval_batch, .batch_size = config.batch_size, .seed = seed};
}

inline Vec ToDouble(std::span<const float> x) { return Vec(x.begin(), x.end()); }
inline std::vector<float> Copy(std::span<const float> x) { return {x.begin(), x.end()}; }
inline bool SameBytes(std::span<const float> a, std::span<const float> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}
inline bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

// A synthetic replay batch from (salt, kTest, 7). Rows b % 6: 1 terminated, 2 truncated, 4 both,
// 5 truncated.
inline SampledBatch MakeBatch(int B, int obs_dim, int act_dim, uint64_t salt) {
  SampledBatch batch(B, obs_dim, act_dim);
  core::RngStream rng(salt, core::StreamPurpose::kTest, 7);
  for (float& x : batch.obs) x = static_cast<float>(rng.Uniform(-1.5, 1.5));
  for (float& x : batch.action) x = static_cast<float>(rng.Uniform(-0.95, 0.95));
  for (float& x : batch.reward) x = static_cast<float>(rng.Uniform(-1.0, 2.0));
  for (float& x : batch.next_obs) x = static_cast<float>(rng.Uniform(-1.5, 1.5));
  for (int b = 0; b < B; ++b) {
    batch.terminated[b] = (b % 6 == 1 || b % 6 == 4) ? 1 : 0;
    batch.truncated[b] = (b % 6 == 2 || b % 6 == 4 || b % 6 == 5) ? 1 : 0;
    batch.indices[b] = b;
  }
  return batch;
}

// rows x obs_dim observations from (salt, kTest, 8).
inline std::vector<float> RandomObs(int rows, int obs_dim, uint64_t salt) {
  std::vector<float> obs(static_cast<size_t>(rows) * obs_dim);
  core::RngStream rng(salt, core::StreamPurpose::kTest, 8);
  for (float& x : obs) x = static_cast<float>(rng.Uniform(-1.5, 1.5));
  return obs;
}

// [copies x B x (S+A)] rows [s_b, a_(k)b]; actions [copies x B x A].
inline Vec ConcatInput(const float* obs, const Vec& actions, int B, int copies, int S, int A) {
  Vec x(static_cast<size_t>(copies) * B * (S + A));
  for (int k = 0; k < copies; ++k) {
    for (int b = 0; b < B; ++b) {
      double* row = &x[(static_cast<size_t>(k) * B + b) * (S + A)];
      for (int i = 0; i < S; ++i) row[i] = obs[b * S + i];
      for (int j = 0; j < A; ++j) row[S + j] = actions[(static_cast<size_t>(k) * B + b) * A + j];
    }
  }
  return x;
}

// One soft squashed-Gaussian head (§1.2a literally): mu_logstd_row holds μ[A] then log σ[A]
// (log σ clamped to [-18, 4.6]); u = μ + σ ε, a = tanh(u) into a_out[A]; returns
// log π = Σ_j [log N(u_j; μ_j, σ_j) − 2 (log 2 − u_j − softplus(−2 u_j))].
inline double SquashedSample(const double* mu_logstd_row, int A, const float* eps, double* a_out) {
  double log_pi = 0;
  for (int j = 0; j < A; ++j) {
    const double mu = mu_logstd_row[j];
    const double log_std = std::clamp(mu_logstd_row[A + j], -18.0, 4.6);
    const double sigma = std::exp(log_std);
    const double u = mu + sigma * double{eps[j]};
    a_out[j] = std::tanh(u);
    const double z = (u - mu) / sigma;
    const double log_normal = -0.5 * z * z - log_std - 0.5 * std::log(2 * std::numbers::pi);
    const double x = -2 * u;
    const double softplus = x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x));
    log_pi += log_normal - 2 * (std::log(2.0) - u - softplus);
  }
  return log_pi;
}

// torch.optim.Adam, in double: the step being taken is t (>= 1).
inline void AdamDouble(const kernels::AdamConfig& c, int64_t t, Vec& p, Vec& m, Vec& v,
                       const Vec& g) {
  const double bc1 = 1 - std::pow(c.beta1, static_cast<double>(t));
  const double bc2 = 1 - std::pow(c.beta2, static_cast<double>(t));
  for (size_t i = 0; i < p.size(); ++i) {
    m[i] = c.beta1 * m[i] + (1 - c.beta1) * g[i];
    v[i] = c.beta2 * v[i] + (1 - c.beta2) * g[i] * g[i];
    p[i] -= (c.lr / bc1) * m[i] / (std::sqrt(v[i]) / std::sqrt(bc2) + c.eps);
  }
}

inline Vec CentralDifferences(const std::function<double(const Vec&)>& f, Vec x, double h) {
  Vec g(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    const double x0 = x[i];
    x[i] = x0 + h;
    const double fp = f(x);
    x[i] = x0 - h;
    const double fm = f(x);
    x[i] = x0;
    g[i] = (fp - fm) / (2 * h);
  }
  return g;
}

inline double MaxAbs(const Vec& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

inline double MeanOf(const Vec& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

// The ensemble reference forward in double: out [K x rows x out_dim].
inline Vec RefForward(const kernels::EnsembleMlpShape& shape, const Vec& params, const Vec& x,
                      kernels::InputMode mode, int rows) {
  Vec out(static_cast<size_t>(shape.num_members) * rows * shape.out_dim);
  kernels::ref::EnsembleForward<double>(shape, params.data(), x.data(), mode, rows, out.data());
  return out;
}

// The parameter gradient of Σ d_out ⊙ out in double.
inline Vec RefParamGrad(const kernels::EnsembleMlpShape& shape, const Vec& params, const Vec& x,
                        kernels::InputMode mode, int rows, const Vec& d_out) {
  Vec grad(params.size());
  kernels::ref::EnsembleBackward<double>(shape, params.data(), x.data(), mode, rows, d_out.data(),
                                         grad.data(), {}, nullptr);
  return grad;
}

// (1 − τ) target + τ online.
inline Vec Polyak(const Vec& target, std::span<const float> online, double tau) {
  Vec out(target.size());
  for (size_t i = 0; i < out.size(); ++i) out[i] = (1 - tau) * target[i] + tau * online[i];
  return out;
}

// The gradient an Adam step used, recovered from its first moment (float β1 = 0.9):
// m_t = β1 m_{t−1} + (1 − β1) g.
inline Vec GradFromAdamMoment(std::span<const float> m_new, const Vec& m_old) {
  Vec g(m_new.size());
  for (size_t i = 0; i < g.size(); ++i) {
    g[i] = (double{m_new[i]} - double{0.9f} * m_old[i]) / double{0.1f};
  }
  return g;
}

// Adds `delta` to every weight and bias of ensemble member `member`.
inline void ShiftMember(const kernels::EnsembleMlpShape& shape, std::span<float> params,
                        int member, float delta) {
  for (int l = 0; l < shape.num_layers; ++l) {
    const int64_t w = shape.WeightOffset(l, member), b = shape.BiasOffset(l, member);
    for (int64_t i = 0; i < int64_t{shape.LayerOutDim(l)} * shape.LayerInDim(l); ++i) {
      params[w + i] += delta;
    }
    for (int64_t i = 0; i < shape.LayerOutDim(l); ++i) params[b + i] += delta;
  }
}

// Elementwise |actual − expected| <= abs_tol + rel_tol·|expected|; reports the first misses.
template <typename A>
inline void ExpectClose(const A& actual, const Vec& expected, double abs_tol, double rel_tol,
                        const std::string& what) {
  ASSERT_EQ(actual.size(), expected.size()) << what;
  int misses = 0;
  for (size_t i = 0; i < expected.size(); ++i) {
    const double d = std::abs(double{actual[i]} - expected[i]);
    if (!(d <= abs_tol + rel_tol * std::abs(expected[i]))) {
      if (++misses <= 5) {
        ADD_FAILURE() << what << "[" << i << "]: " << double{actual[i]} << " vs " << expected[i]
                      << " (diff " << d << ")";
      }
    }
  }
  EXPECT_EQ(misses, 0) << what << ": " << misses << " of " << expected.size() << " off";
}


// Two updates on good batches, then one whose row 3 has a NaN, +inf or -inf reward: each time a
// fresh agent (make_agent()) throws core::Error(kNumerical) naming gradient step 2 and `what`.
template <typename MakeAgent, typename MakeBatchFn>
void ExpectNonFiniteRewardDiverges(MakeAgent make_agent, MakeBatchFn make_batch,
                                   const std::string& what) {
  core::ThreadPool pool(1);
  for (float bad : {std::nanf(""), INFINITY, -INFINITY}) {
    auto agent = make_agent();
    agent.Update(pool, make_batch(1));
    agent.Update(pool, make_batch(2));
    SampledBatch batch = make_batch(3);
    batch.reward[3] = bad;
    try {
      agent.Update(pool, batch);
      ADD_FAILURE() << "no error for reward " << bad;
    } catch (const core::Error& e) {
      EXPECT_EQ(e.kind(), core::ErrorKind::kNumerical);
      EXPECT_TRUE(Contains(e.what(), "diverged at gradient step 2")) << e.what();
      EXPECT_TRUE(Contains(e.what(), what)) << e.what();
    }
  }
}

}  // namespace pbac::agents::test
