// agents/ben.h: BEN's update (algorithms.md §7) on tiny synthetic batches, checked against
// independent double-precision computations:
// - the noisy target action clamp(tanh(o(s')) + σ ε, ±0.9999) (kTargetNoise), the target moments
//   of the K−1 Gaussian target members (μ_e, biased var_e, var_a), y_μ, y_v and V_y under both
//   target_variance switches; the bootstrap mask (kBootstrapMask); the masked KL (c = 1 or ½)
//   plus the stop-gradient consistency term; the critic gradient by central differences of that
//   loss with the stopped mean held fixed, and the torch-style Adam step;
// - the actor loss −mean_b μ_{K−1}(s_b, a_b) at the noisy action (kActorNoise) through the
//   updated critics, deterministic member only; its gradient by central differences; Adam;
//   the actor target's and the critic targets' Polyak steps; target_policy = target_actor;
// - acting (per-env kPolicyNoise streams, clamp), evaluation (tanh(o), no clamp), thread-count
//   determinism, checkpoints, divergence and config validation.
#include "agents/ben.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <functional>
#include <numeric>
#include <span>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/checkpoint_file.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "kernels/ensemble_mlp.h"
#include "kernels/pbac_loss.h"
#include "kernels/ref/ensemble_mlp_ref.h"
#include "kernels/squashed_gaussian.h"
#include "tests/agents/agent_reference.h"

namespace pbac::agents {
namespace {

using core::StreamPurpose;
using kernels::Activation;
using kernels::InputMode;
using namespace test;  // the shared references (agent_reference.h)

constexpr int kObs = 3;
constexpr int kAct = 2;
constexpr uint64_t kSeed = 123456789;
constexpr double kClamp = 0.9999f;  // the agent's float bound

SampledBatch MakeBatch(int B, uint64_t salt) { return test::MakeBatch(B, kObs, kAct, salt); }
std::vector<float> RandomObs(int rows, uint64_t salt) { return test::RandomObs(rows, kObs, salt); }

using BenCase = test::WithBatch<BenConfig, 8>;

// K = 4 (three Gaussian members), tiny nets; γ, τ, σ, κ and the learning rates off their
// defaults so each is visible; κ large enough that the mask has zeros.
BenCase SmallBen(int B = 8) {
  BenCase c;
  c.num_critics = 4;
  c.batch_size = B;
  c.gamma = 0.9;
  c.tau = 0.3;
  c.exploration_noise = 0.2;
  c.bootstrap_rate = 0.3;
  c.actor_lr = 5e-3;
  c.critic_lr = 2e-3;
  c.actor_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kCrelu,
                     .layer_norm = true};
  c.critic_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kRelu,
                      .layer_norm = false};
  return c;
}

AgentDims Dims(const BenCase& c, int envs, int eval_rows, uint64_t seed) {
  return test::DimsFor(c, kObs, kAct, envs, eval_rows, seed);
}

// ---------------------------------------------------------------------------------------------
// An independent double-precision model of the agent's networks.

struct Model {
  BenConfig c;
  int S = kObs, A = kAct, K = 0;
  kernels::EnsembleMlpShape actor_shape, critic_shape;

  explicit Model(const BenConfig& config) : c(config), K(config.num_critics) {
    actor_shape = config.actor_network.Shape(1, S, A);
    critic_shape = config.critic_network.Shape(K, S + A, 2);
  }
  // tanh(o) [rows x A].
  Vec Tanh(const Vec& params, const float* obs, int rows) const {
    const Vec x(obs, obs + static_cast<size_t>(rows) * S);
    Vec out = test::RefForward(actor_shape, params, x, InputMode::kShared, rows);
    for (double& v : out) v = std::tanh(v);
    return out;
  }
  // clamp(tanh(o) + σ ε, ±0.9999) [rows x A].
  Vec Noisy(const Vec& params, const float* obs, int rows, const std::vector<float>& eps) const {
    Vec a = Tanh(params, obs, rows);
    for (size_t i = 0; i < a.size(); ++i) {
      a[i] = std::clamp(a[i] + c.exploration_noise * double{eps[i]}, -kClamp, kClamp);
    }
    return a;
  }
  // [K x B x 2]: (μ, log v) of every member at [s_b, a_b].
  Vec CriticOut(const Vec& params, const float* obs, const Vec& actions, int B) const {
    const Vec x = ConcatInput(obs, actions, B, 1, S, A);
    return test::RefForward(critic_shape, params, x, InputMode::kShared, B);
  }
};

double Mu(const Vec& out, int B, int k, int b) { return out[(static_cast<size_t>(k) * B + b) * 2]; }
double LogVar(const Vec& out, int B, int k, int b) {
  return out[(static_cast<size_t>(k) * B + b) * 2 + 1];
}

struct Snapshot {
  Vec critic, target, actor, actor_target;
  Vec critic_m, critic_v, actor_m, actor_v;
  int64_t critic_step = 0, actor_step = 0;
};

Snapshot Take(Ben& agent) {
  Snapshot s;
  s.critic = ToDouble(agent.critics().params());
  s.target = ToDouble(agent.critics().target_params());
  s.actor = ToDouble(agent.actor().params());
  s.actor_target = ToDouble(agent.actor().target_params());
  s.critic_m = ToDouble(agent.critics().adam_state().m);
  s.critic_v = ToDouble(agent.critics().adam_state().v);
  s.critic_step = agent.critics().adam_state().step;
  s.actor_m = ToDouble(agent.actor().adam_state().m);
  s.actor_v = ToDouble(agent.actor().adam_state().v);
  s.actor_step = agent.actor().adam_state().step;
  return s;
}

struct RefTargets {
  Vec y_mu, y_v, v_y;
  int clamped = 0;  // entries of a' at the clamp
};

RefTargets RefTarget(const Model& md, const Snapshot& s, const SampledBatch& batch, int64_t t,
                     uint64_t seed, bool use_target_actor) {
  const int B = static_cast<int>(batch.batch_size), A = md.A, G = md.K - 1;
  std::vector<float> eps(static_cast<size_t>(B) * A);
  kernels::FillStandardNormal({seed, StreamPurpose::kTargetNoise, 0}, static_cast<uint64_t>(t), B,
                              A, eps);
  const Vec a_next =
      md.Noisy(use_target_actor ? s.actor_target : s.actor, batch.next_obs.data(), B, eps);
  RefTargets r;
  for (double a : a_next) r.clamped += std::abs(a) >= kClamp;
  const Vec out = md.CriticOut(s.target, batch.next_obs.data(), a_next, B);
  const double g = md.c.gamma;
  for (int b = 0; b < B; ++b) {
    double mean = 0, var_a = 0;
    for (int k = 0; k < G; ++k) {
      mean += Mu(out, B, k, b) / G;
      var_a += std::clamp(std::exp(LogVar(out, B, k, b)), 1e-4, 10.0) / G;
    }
    double var_e = 0;
    for (int k = 0; k < G; ++k) var_e += (Mu(out, B, k, b) - mean) * (Mu(out, B, k, b) - mean) / G;
    const double nd = batch.terminated[b] ? 0.0 : 1.0;
    const double y_mu = double{batch.reward[b]} + g * nd * mean;
    const double y_v = std::clamp(g * g * nd * (var_e + var_a), 0.01, 100.0);
    const double v = md.c.target_variance == BenTargetVariance::kExpOfVariance ? std::exp(y_v) : y_v;
    r.y_mu.push_back(y_mu);
    r.y_v.push_back(y_v);
    r.v_y.push_back(std::clamp(v, 1e-4, 10.0));
  }
  return r;
}

struct CriticLossParts {
  double kl = 0, consistency = 0, q_mean = 0;
};

// The critic loss at `params`; `stopped` [B] is sg(mean_{k<K} μ_kb) (computed by the caller at
// the pre-update parameters and held fixed, so differences respect the stop-gradient).
CriticLossParts RefCriticLoss(const Model& md, const Vec& params, const SampledBatch& batch,
                              const RefTargets& tg, const std::vector<uint8_t>& mask,
                              const Vec& stopped) {
  const int B = static_cast<int>(batch.batch_size), G = md.K - 1;
  const Vec out = md.CriticOut(params, batch.obs.data(), ToDouble(batch.action), B);
  const double c = md.c.kl_log_ratio == BenKlLogRatio::kHalf ? 0.5 : 1.0;
  CriticLossParts p;
  for (int b = 0; b < B; ++b) {
    for (int k = 0; k < G; ++k) {
      if (!mask[static_cast<size_t>(k) * B + b]) continue;
      const double vq = std::clamp(std::exp(LogVar(out, B, k, b)), 1e-4, 10.0);
      const double d = tg.y_mu[b] - Mu(out, B, k, b);
      p.kl += c * (std::log(vq) - std::log(tg.v_y[b])) + (tg.v_y[b] + d * d) / (2 * vq) - 0.5;
    }
    const double e = stopped[b] - Mu(out, B, G, b);
    p.consistency += e * e / B;
    p.q_mean += Mu(out, B, G, b) / B;
  }
  p.kl /= double(G) * B;
  return p;
}

// −mean_b μ_member(s_b, a_b) with a_b the noisy action of `actor` under eps.
double RefActorLoss(const Model& md, const Vec& actor, const Vec& critic,
                    const SampledBatch& batch, const std::vector<float>& eps, int member) {
  const int B = static_cast<int>(batch.batch_size);
  const Vec a = md.Noisy(actor, batch.obs.data(), B, eps);
  const Vec out = md.CriticOut(critic, batch.obs.data(), a, B);
  double loss = 0;
  for (int b = 0; b < B; ++b) loss -= Mu(out, B, member, b) / B;
  return loss;
}

struct CheckedInfo {
  int clamped_target = 0, clamped_actor = 0, masked_out = 0;
  double target_mean_other_actor = 0, target_mean = 0;
};

// Runs agent.Update and checks every piece of it against the reference.
CheckedInfo CheckedUpdate(Ben& agent, core::ThreadPool& pool, const SampledBatch& batch,
                          uint64_t seed) {
  const BenConfig& c = agent.config();
  const Model md(c);
  const int B = static_cast<int>(batch.batch_size), K = md.K, G = K - 1, A = md.A;
  const Snapshot s = Take(agent);
  const int64_t t = agent.num_updates();
  SCOPED_TRACE("update " + std::to_string(t));
  CheckedInfo info;
  const bool target_actor = c.target_policy == BenTargetPolicy::kTargetActor;

  // (1) target.
  const RefTargets tg = RefTarget(md, s, batch, t, seed, target_actor);
  const RefTargets other = RefTarget(md, s, batch, t, seed, !target_actor);
  info.clamped_target = tg.clamped;
  // (2) mask, loss, gradient, Adam.
  std::vector<uint8_t> mask(static_cast<size_t>(G) * B);
  kernels::DrawBootstrapMask({{seed, StreamPurpose::kBootstrapMask, 0}, static_cast<uint64_t>(t),
                              c.bootstrap_rate},
                             {mask.data(), G, B});
  for (uint8_t m : mask) info.masked_out += m == 0;
  const Vec out0 = md.CriticOut(s.critic, batch.obs.data(), ToDouble(batch.action), B);
  Vec stopped(B, 0.0);
  for (int b = 0; b < B; ++b) {
    for (int k = 0; k < K; ++k) stopped[b] += Mu(out0, B, k, b) / K;
  }
  const CriticLossParts parts = RefCriticLoss(md, s.critic, batch, tg, mask, stopped);
  const Vec critic_grad = CentralDifferences(
      [&](const Vec& theta) {
        const CriticLossParts p = RefCriticLoss(md, theta, batch, tg, mask, stopped);
        return p.kl + p.consistency;
      },
      s.critic, 1e-6);
  Vec critic_after = s.critic, cm = s.critic_m, cv = s.critic_v;
  AdamDouble({.lr = c.critic_lr}, s.critic_step + 1, critic_after, cm, cv, critic_grad);

  const std::span<const Metric> metrics = agent.Update(pool, batch);
  const BenUpdateMetrics m = agent.last_metrics();
  EXPECT_EQ(agent.num_updates(), t + 1);

  const std::span<const uint8_t> got_mask = agent.last_mask();
  EXPECT_EQ(std::vector<uint8_t>(got_mask.begin(), got_mask.end()), mask);
  const double y_mean = test::MeanOf(tg.y_mu), yv_mean = test::MeanOf(tg.y_v);
  info.target_mean = y_mean;
  info.target_mean_other_actor = test::MeanOf(other.y_mu);
  EXPECT_NEAR(m.target_mean, y_mean, 1e-5 * std::max(1.0, std::abs(y_mean)));
  EXPECT_NEAR(m.target_variance, yv_mean, 1e-5 * std::max(1.0, std::abs(yv_mean)));
  EXPECT_NEAR(m.kl_loss, parts.kl, 2e-5 * std::max(1.0, std::abs(parts.kl)));
  EXPECT_NEAR(m.consistency_loss, parts.consistency,
              2e-5 * std::max(1e-3, std::abs(parts.consistency)));
  EXPECT_NEAR(m.critic_loss, parts.kl + parts.consistency,
              2e-5 * std::max(1.0, std::abs(parts.kl + parts.consistency)));
  EXPECT_EQ(m.critic_loss, m.kl_loss + m.consistency_loss);
  EXPECT_NEAR(m.q_mean, parts.q_mean, 1e-5 * std::max(1.0, std::abs(parts.q_mean)));

  EXPECT_GT(MaxAbs(critic_grad), 1e-3);
  ExpectClose(agent.critics().grads(), critic_grad, 2e-5 * MaxAbs(critic_grad), 1e-4,
              "critic grad vs finite differences");
  EXPECT_EQ(agent.critics().adam_state().step, s.critic_step + 1);
  ExpectClose(agent.critics().params(), critic_after, 1e-7, 1e-5, "critic params after Adam");

  // (3) actor through the updated critics, the deterministic member alone.
  const Vec critic_post = ToDouble(agent.critics().params());
  std::vector<float> eps(static_cast<size_t>(B) * A);
  kernels::FillStandardNormal({seed, StreamPurpose::kActorNoise, 0}, static_cast<uint64_t>(t), B,
                              A, eps);
  for (double a : md.Noisy(s.actor, batch.obs.data(), B, eps)) info.clamped_actor += std::abs(a) >= kClamp;
  const double a_loss = RefActorLoss(md, s.actor, critic_post, batch, eps, G);
  EXPECT_NEAR(m.actor_loss, a_loss, 1e-5 * std::max(1.0, std::abs(a_loss)));
  const Vec g_fd = CentralDifferences(
      [&](const Vec& phi) { return RefActorLoss(md, phi, critic_post, batch, eps, G); }, s.actor,
      1e-6);
  EXPECT_GT(MaxAbs(g_fd), 1e-3);
  const Vec g_agent = test::GradFromAdamMoment(agent.actor().adam_state().m, s.actor_m);
  ExpectClose(g_agent, g_fd, 1e-4 * MaxAbs(g_fd), 1e-3, "actor grad vs finite differences");
  // The gradient through another member (here the mean of all members) is a different one: the
  // check above can tell "the deterministic member" from other readings.
  {
    const Vec g_mean = CentralDifferences(
        [&](const Vec& phi) {
          double l = 0;
          for (int k = 0; k < K; ++k) l += RefActorLoss(md, phi, critic_post, batch, eps, k) / K;
          return l;
        },
        s.actor, 1e-6);
    Vec diff(g_mean.size());
    for (size_t i = 0; i < diff.size(); ++i) diff[i] = g_mean[i] - g_fd[i];
    EXPECT_GT(MaxAbs(diff), 1e-2 * MaxAbs(g_fd));
  }
  EXPECT_EQ(agent.actor().adam_state().step, s.actor_step + 1);
  Vec actor_after = s.actor, am = s.actor_m, av = s.actor_v;
  AdamDouble({.lr = c.actor_lr}, s.actor_step + 1, actor_after, am, av, g_fd);
  ExpectClose(agent.actor().params(), actor_after, 1e-7, 1e-5, "actor params after Adam");

  // (4) Polyak: the actor target every update, the critic targets.
  ExpectClose(agent.actor().target_params(),
              test::Polyak(s.actor_target, agent.actor().params(), c.tau), 1e-7, 1e-6,
              "actor target after Polyak");
  ExpectClose(agent.critics().target_params(), test::Polyak(s.target, agent.critics().params(), c.tau),
              1e-7, 1e-6, "critic targets after Polyak");

  // (5) metrics: names in order, the typed values.
  const std::vector<std::string> names = {"critic_loss", "kl_loss",     "consistency_loss",
                                          "actor_loss",  "qf_mean",     "target_mean",
                                          "target_variance"};
  EXPECT_EQ(agent.MetricNames(), names);
  const std::vector<double> values = {m.critic_loss, m.kl_loss,     m.consistency_loss,
                                      m.actor_loss,  m.q_mean,      m.target_mean,
                                      m.target_variance};
  EXPECT_EQ(metrics.size(), names.size());
  for (size_t i = 0; i < std::min(metrics.size(), names.size()); ++i) {
    EXPECT_EQ(std::string(metrics[i].name), names[i]);
    EXPECT_EQ(metrics[i].value, values[i]) << names[i];
  }
  return info;
}

std::vector<CheckedInfo> RunChecked(const BenCase& c, uint64_t seed, int updates) {
  core::ThreadPool pool(1);
  Ben agent(c, Dims(c, 2, 3, seed));
  std::vector<CheckedInfo> infos;
  for (int u = 0; u < updates; ++u) {
    const std::vector<float> obs = RandomObs(2, 100 + u);
    std::vector<float> actions(2 * kAct);
    const std::vector<uint8_t> starts = {uint8_t(u == 0), 0};
    agent.Act(pool, {obs.data(), 2, kObs}, starts, {actions.data(), 2, kAct});
    infos.push_back(CheckedUpdate(agent, pool, MakeBatch(c.batch_size, 500 + u), seed));
    if (::testing::Test::HasFailure()) break;
  }
  return infos;
}

// ---------------------------------------------------------------------------------------------
// 1: the update.

TEST(BenUpdate, MatchesReferenceWithTheCodesSwitches) {
  const std::vector<CheckedInfo> infos = RunChecked(SmallBen(8), kSeed, 3);
  ASSERT_EQ(infos.size(), 3u);
  int masked = 0;
  for (const CheckedInfo& i : infos) masked += i.masked_out;
  EXPECT_GT(masked, 0);  // the mask has zeros: masking is visible
  // The online noisy actor feeds the target; the target actor (Polyak copy) would differ after
  // the first update.
  EXPECT_EQ(infos[0].target_mean, infos[0].target_mean_other_actor);
  EXPECT_GT(std::abs(infos[2].target_mean - infos[2].target_mean_other_actor), 1e-7);
}

TEST(BenUpdate, MatchesReferenceWithTheOtherSwitchesAndClampedActions) {
  BenCase c = SmallBen(7);
  c.target_variance = BenTargetVariance::kVariance;
  c.kl_log_ratio = BenKlLogRatio::kHalf;
  c.target_policy = BenTargetPolicy::kTargetActor;
  c.exploration_noise = 1.5;  // many actions at the clamp: their actor gradient is cut
  c.target_init = TargetInit::kCopy;
  c.actor_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kRelu,
                     .layer_norm = false};
  c.critic_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kCrelu,
                      .layer_norm = true};
  const std::vector<CheckedInfo> infos = RunChecked(c, kSeed + 1, 3);
  ASSERT_EQ(infos.size(), 3u);
  int clamped_target = 0, clamped_actor = 0;
  for (const CheckedInfo& i : infos) {
    clamped_target += i.clamped_target;
    clamped_actor += i.clamped_actor;
  }
  EXPECT_GT(clamped_target, 0);
  EXPECT_GT(clamped_actor, 0);
  EXPECT_GT(std::abs(infos[2].target_mean - infos[2].target_mean_other_actor), 1e-7);
}

TEST(BenUpdate, SwitchesChangeTheUpdate) {
  // Each switch alone changes the critic step (kl / V_y), or the target (target_policy after
  // the actor target has moved away from the actor).
  core::ThreadPool pool(1);
  const BenCase base = SmallBen(8);
  const auto run = [&](const BenCase& c) {
    Ben agent(c, Dims(c, 1, 1, kSeed));
    agent.Update(pool, MakeBatch(c.batch_size, 11));
    agent.Update(pool, MakeBatch(c.batch_size, 12));
    return agent.last_metrics();
  };
  const BenUpdateMetrics m0 = run(base);
  BenCase v = base, h = base, ta = base;
  v.target_variance = BenTargetVariance::kVariance;
  h.kl_log_ratio = BenKlLogRatio::kHalf;
  ta.target_policy = BenTargetPolicy::kTargetActor;
  EXPECT_NE(run(v).kl_loss, m0.kl_loss);
  EXPECT_NE(run(h).kl_loss, m0.kl_loss);
  EXPECT_NE(run(ta).target_mean, m0.target_mean);
}

TEST(BenUpdate, DefaultsAndIndependentTargets) {
  const BenConfig d;
  EXPECT_EQ(d.num_critics, 10);
  EXPECT_EQ(d.bootstrap_rate, 0.05);
  EXPECT_EQ(d.exploration_noise, 0.1);
  EXPECT_EQ(d.target_variance, BenTargetVariance::kExpOfVariance);
  EXPECT_EQ(d.kl_log_ratio, BenKlLogRatio::kNoHalf);
  EXPECT_EQ(d.target_policy, BenTargetPolicy::kOnlineNoisy);
  EXPECT_EQ(d.target_init, TargetInit::kIndependent);
  Ben agent(SmallBen(), Dims(SmallBen(), 1, 1, kSeed));
  EXPECT_FALSE(SameBytes(agent.critics().params(), agent.critics().target_params()));
  EXPECT_TRUE(SameBytes(agent.actor().params(), agent.actor().target_params()));
}

// ---------------------------------------------------------------------------------------------
// 2: acting and evaluation.

TEST(BenAct, NoisyClampedActionsFromPerEnvStreams) {
  BenCase c = SmallBen();
  c.exploration_noise = 0.7;  // some actions reach the clamp
  const Model md(c);
  constexpr int kEnvs = 3;
  core::ThreadPool pool(1);
  Ben agent(c, Dims(c, kEnvs, 2, kSeed));
  std::vector<core::RngStream> noise;
  for (int i = 0; i < kEnvs; ++i) noise.emplace_back(kSeed, StreamPurpose::kPolicyNoise, i);
  int clamped = 0;
  for (int st = 0; st < 8; ++st) {
    if (st == 3) agent.Update(pool, MakeBatch(c.batch_size, 8));  // updates touch no env stream
    const std::vector<float> obs = RandomObs(kEnvs, 900 + st);
    std::vector<uint8_t> starts(kEnvs, st == 0 ? 1 : 0);
    std::vector<float> actions(kEnvs * kAct);
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    const Vec mean = md.Tanh(ToDouble(agent.actor().params()), obs.data(), kEnvs);
    for (int e = 0; e < kEnvs; ++e) {
      for (int j = 0; j < kAct; ++j) {
        const double expected =
            std::clamp(mean[e * kAct + j] + c.exploration_noise * noise[e].Normal(), -kClamp, kClamp);
        clamped += std::abs(expected) >= kClamp;
        EXPECT_NEAR(actions[e * kAct + j], expected, 1e-6) << "env " << e << " step " << st;
        EXPECT_LE(std::abs(actions[e * kAct + j]), 0.9999f);
      }
    }
  }
  EXPECT_GT(clamped, 0);
}

TEST(BenEval, TanhOfTheOutputWithoutClamp) {
  const BenCase c = SmallBen();
  const Model md(c);
  core::ThreadPool pool(1);
  Ben agent(c, Dims(c, 1, 4, kSeed));
  const std::vector<float> obs = RandomObs(4, 77);
  std::vector<float> actions(4 * kAct), again(4 * kAct);
  agent.ActEval(pool, {obs.data(), 4, kObs}, {actions.data(), 4, kAct});
  agent.ActEval(pool, {obs.data(), 4, kObs}, {again.data(), 4, kAct});
  EXPECT_TRUE(SameBytes(actions, again));
  ExpectClose(actions, md.Tanh(ToDouble(agent.actor().params()), obs.data(), 4), 1e-6, 0,
              "tanh(o)");
  // Saturate the output (scale the last layer): tanh(o) reaches ±1, beyond the ±0.9999 clamp of
  // training actions.
  const kernels::EnsembleMlpShape& shape = agent.actor().mlp().shape();
  const int last = shape.num_layers - 1;
  std::span<float> p = agent.actor().params();
  for (int64_t i = shape.LayerOffset(last); i < shape.NumParams(); ++i) p[i] *= 1000.0f;
  agent.ActEval(pool, {obs.data(), 4, kObs}, {actions.data(), 4, kAct});
  const Vec expected = md.Tanh(ToDouble(agent.actor().params()), obs.data(), 4);
  ExpectClose(actions, expected, 1e-6, 0, "saturated tanh(o)");
  int beyond = 0;
  for (float a : actions) beyond += std::abs(a) > 0.9999f;
  EXPECT_GT(beyond, 0);
}

// ---------------------------------------------------------------------------------------------
// 3: determinism, checkpoints, divergence, validation.

struct AgentRun {
  std::vector<float> critic, target, actor, actor_target, actions;
  std::vector<double> metrics;
  std::vector<uint8_t> masks;
};

AgentRun RunAgent(const BenCase& c, int threads, uint64_t seed) {
  core::ThreadPool pool(threads);
  constexpr int kEnvs = 3;
  Ben agent(c, Dims(c, kEnvs, 4, seed));
  AgentRun run;
  for (int u = 0; u < 4; ++u) {
    const std::vector<float> obs = RandomObs(kEnvs, 40 + u);
    std::vector<float> actions(kEnvs * kAct);
    const std::vector<uint8_t> starts = {uint8_t(u == 0), 0, 1};
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    run.actions.insert(run.actions.end(), actions.begin(), actions.end());
    for (const Metric& m : agent.Update(pool, MakeBatch(c.batch_size, 60 + u))) {
      run.metrics.push_back(m.value);
    }
    run.masks.insert(run.masks.end(), agent.last_mask().begin(), agent.last_mask().end());
  }
  const std::vector<float> obs = RandomObs(4, 99);
  std::vector<float> eval(4 * kAct);
  agent.ActEval(pool, {obs.data(), 4, kObs}, {eval.data(), 4, kAct});
  run.actions.insert(run.actions.end(), eval.begin(), eval.end());
  run.critic = Copy(agent.critics().params());
  run.target = Copy(agent.critics().target_params());
  run.actor = Copy(agent.actor().params());
  run.actor_target = Copy(agent.actor().target_params());
  return run;
}

TEST(BenDeterminism, ThreadCountDoesNotChangeAnything) {
  BenCase c = SmallBen();
  c.batch_size = 160;  // B >= 128: the kernels split rows over threads
  c.actor_network.hidden_dim = 16;
  c.critic_network.hidden_dim = 16;
  const AgentRun one = RunAgent(c, 1, kSeed);
  for (int threads : {2, 3}) {
    SCOPED_TRACE("threads " + std::to_string(threads));
    const AgentRun other = RunAgent(c, threads, kSeed);
    EXPECT_TRUE(SameBytes(one.critic, other.critic));
    EXPECT_TRUE(SameBytes(one.target, other.target));
    EXPECT_TRUE(SameBytes(one.actor, other.actor));
    EXPECT_TRUE(SameBytes(one.actor_target, other.actor_target));
    EXPECT_TRUE(SameBytes(one.actions, other.actions));
    EXPECT_EQ(one.masks, other.masks);
    ASSERT_EQ(one.metrics.size(), other.metrics.size());
    EXPECT_EQ(std::memcmp(one.metrics.data(), other.metrics.data(),
                          one.metrics.size() * sizeof(double)),
              0);
  }
  const AgentRun seed2 = RunAgent(c, 1, kSeed + 1);
  EXPECT_FALSE(SameBytes(one.critic, seed2.critic));
  EXPECT_FALSE(SameBytes(one.actor, seed2.actor));
  EXPECT_FALSE(SameBytes(one.actions, seed2.actions));
}

TEST(BenCheckpoint, LoadedAgentContinuesExactly) {
  BenCase c = SmallBen(7);
  c.target_policy = BenTargetPolicy::kTargetActor;  // the actor target is read: it must be saved
  core::ThreadPool pool(2);
  constexpr int kEnvs = 3;
  const auto path =
      std::filesystem::temp_directory_path() / fmt::format("ben_agent_{}.pbac", ::getpid());
  const auto step = [&](Ben& agent, int u, std::vector<float>& trace) {
    const std::vector<float> obs = RandomObs(kEnvs, 40 + u);
    std::vector<float> actions(kEnvs * kAct), eval(4 * kAct);
    const std::vector<uint8_t> starts = {uint8_t(u % 4 == 0), 0, uint8_t(u % 3 == 0)};
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    for (const Metric& m : agent.Update(pool, MakeBatch(c.batch_size, 60 + u))) {
      trace.push_back(static_cast<float>(m.value));
    }
    for (uint8_t m : agent.last_mask()) trace.push_back(m);
    const std::vector<float> eval_obs = RandomObs(4, 90 + u);
    agent.ActEval(pool, {eval_obs.data(), 4, kObs}, {eval.data(), 4, kAct});
    trace.insert(trace.end(), actions.begin(), actions.end());
    trace.insert(trace.end(), eval.begin(), eval.end());
  };
  Ben saved(c, Dims(c, kEnvs, 4, kSeed));
  std::vector<float> ignored;
  for (int u = 0; u < 5; ++u) step(saved, u, ignored);
  {
    core::CheckpointWriter w;
    saved.SaveState(w, "agent");
    w.Commit(path);
  }
  Ben loaded(c, Dims(c, kEnvs, 4, kSeed));
  loaded.LoadState(core::CheckpointReader::Open(path), "agent");
  EXPECT_EQ(loaded.num_updates(), 5);
  EXPECT_TRUE(SameBytes(saved.actor().target_params(), loaded.actor().target_params()));
  std::vector<float> trace_saved, trace_loaded;
  for (int u = 5; u < 9; ++u) {
    step(saved, u, trace_saved);
    step(loaded, u, trace_loaded);
  }
  EXPECT_TRUE(SameBytes(trace_saved, trace_loaded));
  EXPECT_TRUE(SameBytes(saved.critics().params(), loaded.critics().params()));
  EXPECT_TRUE(SameBytes(saved.critics().target_params(), loaded.critics().target_params()));
  EXPECT_TRUE(SameBytes(saved.actor().params(), loaded.actor().params()));
  EXPECT_TRUE(SameBytes(saved.actor().target_params(), loaded.actor().target_params()));
  Ben fresh(c, Dims(c, kEnvs, 4, kSeed));
  std::vector<float> trace_fresh;
  for (int u = 5; u < 9; ++u) step(fresh, u, trace_fresh);
  EXPECT_FALSE(SameBytes(trace_saved, trace_fresh));
  std::filesystem::remove(path);
}

// Row 3 alone is enough, even where the mask drops it from the KL: the target is checked.
TEST(BenDivergence, NonFiniteRewardThrowsNumerical) {
  const BenCase c = SmallBen(6);
  ExpectNonFiniteRewardDiverges([&] { return Ben(c, Dims(c, 1, 1, kSeed)); },
                                [&](uint64_t salt) { return MakeBatch(c.batch_size, salt); },
                                "Bellman target");
}

TEST(BenConfigValidation, BadValuesThrowUsageNamingTheKey) {
  const std::vector<std::pair<const char*, std::function<void(BenCase&)>>> cases = {
      {"model.num_critics", [](BenCase& c) { c.num_critics = 1; }},
      {"model.bootstrap_rate", [](BenCase& c) { c.bootstrap_rate = 1.0; }},
      {"model.bootstrap_rate", [](BenCase& c) { c.bootstrap_rate = -0.1; }},
      {"model.exploration_noise", [](BenCase& c) { c.exploration_noise = -1; }},
      {"training.gamma", [](BenCase& c) { c.gamma = 1.0; }},
      {"training.tau", [](BenCase& c) { c.tau = 0.0; }},
      {"model.actor_lr", [](BenCase& c) { c.actor_lr = 0; }},
      {"model.critic_lr", [](BenCase& c) { c.critic_lr = std::nan(""); }},
      {"model.actor_hidden_dim", [](BenCase& c) { c.actor_network.hidden_dim = 0; }},
  };
  for (const auto& [key, set] : cases) {
    BenCase c = SmallBen();
    set(c);
    SCOPED_TRACE(key);
    try {
      Ben agent(c, Dims(c, 1, 1, kSeed));
      ADD_FAILURE() << "no error";
    } catch (const core::Error& e) {
      EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
      EXPECT_TRUE(Contains(e.what(), std::string(key) + " = ")) << e.what();
    }
  }
  BenCase ok = SmallBen();
  ok.num_critics = 2;
  ok.bootstrap_rate = 0;
  EXPECT_NO_THROW(Ben(ok, Dims(ok, 1, 1, kSeed)));
}

}  // namespace
}  // namespace pbac::agents
