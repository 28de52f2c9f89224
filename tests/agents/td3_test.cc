// agents/td3.h: TD3's update on tiny synthetic batches, checked against independent
// double-precision computations (algorithms.md §9, §1.7):
// - the smoothed target action clip(μ̄(s') + clip(σ_t ε, ±c), ±1) with the target actor (or the
//   online one, target_policy = online_actor), y = r + γ(1 − terminated) min_k Q̄_k, the critic
//   loss Σ_k mean_b (Q_k − y)², its gradient (kernels::ref::EnsembleBackward<double>) and Adam;
// - the actor loss −mean_b Q_1(s, tanh(o(s))) through the updated critics (first critic only,
//   no clamp), its gradient by central differences, Adam; policy_delay; the Polyak steps of the
//   actor target (actor steps only) and of the critic targets (every update, or with_actor);
// - acting (per-env kPolicyNoise streams), evaluation μ(s), thread-count determinism,
//   checkpoints, divergence, config validation.
#include "agents/td3.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/checkpoint_file.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "core/settings.h"
#include "kernels/ensemble_mlp.h"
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
constexpr uint64_t kSeed = 1357911;

SampledBatch MakeBatch(int B, uint64_t salt) { return test::MakeBatch(B, kObs, kAct, salt); }
std::vector<float> RandomObs(int rows, uint64_t salt) { return test::RandomObs(rows, kObs, salt); }

using Td3Case = test::WithBatch<Td3Config, 6>;

// Tiny networks; γ, τ, the learning rates and the noise scales off their defaults so each one is
// visible. σ_t large and c small so that both clips (noise and action) are active on some rows.
Td3Case SmallTd3(int B = 6) {
  Td3Case c;
  c.batch_size = B;
  c.gamma = 0.9;
  c.tau = 0.3;
  c.actor_lr = 3e-2;  // large: the target and online actors part visibly after one step
  c.critic_lr = 1e-3;
  c.exploration_noise = 0.3;
  c.target_noise = 0.7;
  c.target_noise_clip = 0.4;
  c.actor_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kRelu,
                     .layer_norm = false};
  c.critic_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kCrelu,
                      .layer_norm = true};
  return c;
}

AgentDims Dims(const Td3Case& c, int envs, int eval_rows, uint64_t seed) {
  return test::DimsFor(c, kObs, kAct, envs, eval_rows, seed);
}

// The agent's networks in double.
struct Model {
  Td3Config c;
  int S = kObs, A = kAct, N = 0;
  kernels::EnsembleMlpShape actor_shape, critic_shape;
  explicit Model(const Td3Config& config) : c(config), N(config.num_critics) {
    actor_shape = config.actor_network.Shape(1, S, A);
    critic_shape = config.critic_network.Shape(N, S + A, 1);
  }
  // μ(s) = tanh(o(s)), no clamp: [rows x A].
  Vec Mu(const Vec& actor, const float* obs, int rows) const {
    Vec out = RefForward(actor_shape, actor, Vec(obs, obs + size_t(rows) * S), InputMode::kShared,
                         rows);
    for (double& o : out) o = std::tanh(o);
    return out;
  }
  Vec CriticQ(const Vec& params, const float* obs, const Vec& actions, int B) const {
    return RefForward(critic_shape, params, ConcatInput(obs, actions, B, 1, S, A),
                      InputMode::kShared, B);
  }
};

struct Snapshot {
  Vec critic, target, actor, actor_target, critic_m, critic_v, actor_m, actor_v;
  std::vector<float> actor_f, actor_target_f, target_f;
  int64_t critic_step = 0, actor_step = 0;
};

Snapshot Take(Td3& agent) {
  Snapshot s;
  s.critic = ToDouble(agent.critics().params());
  s.target = ToDouble(agent.critics().target_params());
  s.target_f = Copy(agent.critics().target_params());
  s.actor = ToDouble(agent.actor().params());
  s.actor_f = Copy(agent.actor().params());
  s.actor_target = ToDouble(agent.actor().target_params());
  s.actor_target_f = Copy(agent.actor().target_params());
  s.critic_m = ToDouble(agent.critics().adam_state().m);
  s.critic_v = ToDouble(agent.critics().adam_state().v);
  s.critic_step = agent.critics().adam_state().step;
  s.actor_m = ToDouble(agent.actor().adam_state().m);
  s.actor_v = ToDouble(agent.actor().adam_state().v);
  s.actor_step = agent.actor().adam_state().step;
  return s;
}

// y_b = r_b + γ(1 − terminated_b) min_k Q̄_k(s'_b, a'_b), a' = clip(μ_x(s') + clip(σ_t ε, ±c), ±1)
// with μ_x the actor `policy` (the target actor's or the online actor's parameters).
Vec RefTarget(const Model& md, const Vec& policy, const Vec& target_critic,
              const SampledBatch& batch, int64_t t, uint64_t seed) {
  const int B = static_cast<int>(batch.batch_size), A = md.A;
  std::vector<float> eps(size_t(B) * A);
  kernels::FillStandardNormal({seed, StreamPurpose::kTargetNoise, 0}, uint64_t(t), B, A, eps);
  Vec a = md.Mu(policy, batch.next_obs.data(), B);
  for (size_t i = 0; i < a.size(); ++i) {
    const double noise =
        std::clamp(md.c.target_noise * eps[i], -md.c.target_noise_clip, md.c.target_noise_clip);
    a[i] = std::clamp(a[i] + noise, -1.0, 1.0);
  }
  const Vec q = md.CriticQ(target_critic, batch.next_obs.data(), a, B);
  Vec y(B);
  for (int b = 0; b < B; ++b) {
    double q_min = INFINITY;
    for (int k = 0; k < md.N; ++k) q_min = std::min(q_min, q[size_t(k) * B + b]);
    y[b] = double{batch.reward[b]} + md.c.gamma * (batch.terminated[b] ? 0.0 : 1.0) * q_min;
  }
  return y;
}

// −mean_b Q_1(s_b, μ(s_b)).
double RefActorLoss(const Model& md, const Vec& actor, const Vec& critic,
                    const SampledBatch& batch) {
  const int B = static_cast<int>(batch.batch_size);
  const Vec a = md.Mu(actor, batch.obs.data(), B);
  const Vec q = md.CriticQ(critic, batch.obs.data(), a, B);
  double loss = 0;
  for (int b = 0; b < B; ++b) loss -= q[b];  // member 0
  return loss / B;
}

struct CrossUpdate {
  double actor_loss = 0;  // the last actor step's
};

// Runs agent.Update and checks every piece of it against the reference.
void CheckedUpdate(Td3& agent, core::ThreadPool& pool, const SampledBatch& batch,
                   CrossUpdate& model, uint64_t seed) {
  const Td3Config& c = agent.config();
  const Model md(c);
  const int B = static_cast<int>(batch.batch_size), N = md.N;
  const Snapshot s = Take(agent);
  const int64_t t = agent.num_updates();
  SCOPED_TRACE("update " + std::to_string(t));

  // (1) target, with the configured actor; the other reading differs once they differ.
  const bool use_target_actor = c.target_policy == TargetPolicy::kTargetActor;
  const Vec y = RefTarget(md, use_target_actor ? s.actor_target : s.actor, s.target, batch, t, seed);
  const Vec y_other =
      RefTarget(md, use_target_actor ? s.actor : s.actor_target, s.target, batch, t, seed);
  Vec dq(size_t(N) * B);
  const Vec a = ToDouble(batch.action);
  const Vec q = md.CriticQ(s.critic, batch.obs.data(), a, B);
  double loss = 0;
  for (int k = 0; k < N; ++k) {
    for (int b = 0; b < B; ++b) {
      const double d = q[size_t(k) * B + b] - y[b];
      loss += d * d / B;
      dq[size_t(k) * B + b] = 2 * d / B;
    }
  }
  const Vec grad = RefParamGrad(md.critic_shape, s.critic, ConcatInput(batch.obs.data(), a, B, 1,
                                                                       md.S, md.A),
                                InputMode::kShared, B, dq);
  Vec critic_after = s.critic, cm = s.critic_m, cv = s.critic_v;
  AdamDouble({.lr = c.critic_lr}, s.critic_step + 1, critic_after, cm, cv, grad);

  const std::span<const Metric> metrics = agent.Update(pool, batch);
  const Td3UpdateMetrics m = agent.last_metrics();
  EXPECT_EQ(agent.num_updates(), t + 1);
  const double y_mean = MeanOf(y), q_mean = MeanOf(q);
  EXPECT_NEAR(m.target_mean, y_mean, 1e-5 * std::max(1.0, std::abs(y_mean)));
  if (!SameBytes(s.actor_f, s.actor_target_f)) {
    EXPECT_GT(std::abs(MeanOf(y_other) - y_mean), 1e-4) << "target actor vs online not visible";
  }
  EXPECT_NEAR(m.q_mean, q_mean, 1e-5 * std::max(1.0, std::abs(q_mean)));
  EXPECT_NEAR(m.critic_loss, loss, 2e-5 * std::max(1.0, loss));

  // (2) critic gradient and Adam step.
  ExpectClose(agent.critics().grads(), grad, 2e-5 * MaxAbs(grad), 1e-4, "critic grad");
  EXPECT_EQ(agent.critics().adam_state().step, s.critic_step + 1);
  ExpectClose(agent.critics().params(), critic_after, 1e-7, 1e-5, "critic params after Adam");
  const std::vector<float> critic_post_f = Copy(agent.critics().params());
  const Vec critic_post = ToDouble(critic_post_f);

  // (3) the delayed actor step and the actor target.
  const bool actor_step = t % c.policy_delay == 0;
  EXPECT_EQ(m.actor_updated, actor_step);
  if (actor_step) {
    const double ref_loss = RefActorLoss(md, s.actor, critic_post, batch);
    EXPECT_NEAR(m.actor_loss, ref_loss, 2e-5 * std::max(1.0, std::abs(ref_loss)));
    const Vec g_fd = CentralDifferences(
        [&](const Vec& theta) { return RefActorLoss(md, theta, critic_post, batch); }, s.actor,
        1e-6);
    EXPECT_GT(MaxAbs(g_fd), 1e-3);
    const Vec g_agent = GradFromAdamMoment(agent.actor().adam_state().m, s.actor_m);
    ExpectClose(g_agent, g_fd, 1e-4 * MaxAbs(g_fd), 1e-3, "actor grad vs finite differences");
    EXPECT_EQ(agent.actor().adam_state().step, s.actor_step + 1);
    Vec actor_after = s.actor, am = s.actor_m, av = s.actor_v;
    AdamDouble({.lr = c.actor_lr}, s.actor_step + 1, actor_after, am, av, g_fd);
    ExpectClose(agent.actor().params(), actor_after, 1e-7, 1e-5, "actor params after Adam");
    ExpectClose(agent.actor().target_params(),
                Polyak(s.actor_target, agent.actor().params(), c.tau), 1e-7, 1e-6,
                "actor target after Polyak");
    model.actor_loss = m.actor_loss;
  } else {
    EXPECT_TRUE(SameBytes(agent.actor().params(), s.actor_f));
    EXPECT_TRUE(SameBytes(agent.actor().target_params(), s.actor_target_f));
    EXPECT_EQ(agent.actor().adam_state().step, s.actor_step);
    EXPECT_EQ(m.actor_loss, model.actor_loss);
  }

  // (4) the critic targets.
  const bool critic_targets_move =
      c.target_update == CriticTargetUpdate::kEveryUpdate || actor_step;
  if (critic_targets_move) {
    ExpectClose(agent.critics().target_params(), Polyak(s.target, critic_post_f, c.tau), 1e-7,
                1e-6, "critic targets after Polyak");
  } else {
    EXPECT_TRUE(SameBytes(agent.critics().target_params(), s.target_f));
  }

  // (5) the reported metrics.
  const std::vector<std::string> names = {"critic_loss", "actor_loss", "qf_mean", "target_mean"};
  EXPECT_EQ(agent.MetricNames(), names);
  const std::vector<double> values = {m.critic_loss, m.actor_loss, m.q_mean, m.target_mean};
  ASSERT_EQ(metrics.size(), names.size());
  for (size_t i = 0; i < names.size(); ++i) {
    EXPECT_EQ(std::string(metrics[i].name), names[i]);
    EXPECT_EQ(metrics[i].value, values[i]) << names[i];
  }
}

void RunCheckedUpdates(const Td3Case& c, uint64_t seed, int updates) {
  core::ThreadPool pool(1);
  Td3 agent(c, Dims(c, 2, 3, seed));
  CrossUpdate model;
  for (int u = 0; u < updates; ++u) {
    const std::vector<float> obs = RandomObs(2, 100 + u);
    std::vector<float> actions(2 * kAct);
    const std::vector<uint8_t> starts(2, 0);
    agent.Act(pool, {obs.data(), 2, kObs}, starts, {actions.data(), 2, kAct});
    CheckedUpdate(agent, pool, MakeBatch(c.batch_size, 500 + u), model, seed);
    if (::testing::Test::HasFailure()) return;
  }
}

// ---------------------------------------------------------------------------------------------
// 1: the update.

TEST(Td3Update, MatchesReferenceWithTargetActor) { RunCheckedUpdates(SmallTd3(), kSeed, 4); }

TEST(Td3Update, MatchesReferenceWithOnlineActorInTheTarget) {
  Td3Case c = SmallTd3(5);
  c.target_policy = TargetPolicy::kOnlineActor;
  RunCheckedUpdates(c, kSeed + 1, 4);
}

TEST(Td3Update, CriticTargetsWithActorStepsOnly) {
  Td3Case c = SmallTd3(6);
  c.target_update = CriticTargetUpdate::kWithActor;
  c.policy_delay = 3;
  c.num_critics = 3;
  c.critic_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kRelu,
                      .layer_norm = false};
  RunCheckedUpdates(c, kSeed + 2, 5);
}

TEST(Td3Update, ActorAndActorTargetChangeOnlyOnEvenUpdates) {
  const Td3Case c = SmallTd3();
  ASSERT_EQ(c.policy_delay, 2);  // the default
  core::ThreadPool pool(1);
  Td3 agent(c, Dims(c, 1, 1, kSeed));
  EXPECT_TRUE(SameBytes(agent.actor().params(), agent.actor().target_params()));
  for (int u = 0; u < 5; ++u) {
    const std::vector<float> actor = Copy(agent.actor().params());
    const std::vector<float> actor_target = Copy(agent.actor().target_params());
    const std::vector<float> critic_target = Copy(agent.critics().target_params());
    agent.Update(pool, MakeBatch(c.batch_size, 40 + u));
    EXPECT_EQ(agent.last_metrics().actor_updated, u % 2 == 0) << u;
    EXPECT_EQ(!SameBytes(agent.actor().params(), actor), u % 2 == 0) << u;
    EXPECT_EQ(!SameBytes(agent.actor().target_params(), actor_target), u % 2 == 0) << u;
    EXPECT_FALSE(SameBytes(agent.critics().target_params(), critic_target)) << u;
  }
  EXPECT_EQ(agent.actor().adam_state().step, 3);
  EXPECT_EQ(agent.critics().adam_state().step, 5);
}

// The actor step reads only the first critic: moving critic 2's online parameters leaves the
// actor's gradient (and so its parameters) byte-identical; moving critic 1's does not.
TEST(Td3Update, ActorLossUsesOnlyTheFirstCritic) {
  const Td3Case c = SmallTd3();
  core::ThreadPool pool(1);
  const SampledBatch batch = MakeBatch(c.batch_size, 77);
  Td3 base(c, Dims(c, 1, 1, kSeed)), second(c, Dims(c, 1, 1, kSeed)), first(c, Dims(c, 1, 1, kSeed));
  test::ShiftMember(second.critics().mlp().shape(), second.critics().params(), 1, 0.05f);
  test::ShiftMember(first.critics().mlp().shape(), first.critics().params(), 0, 0.05f);
  base.Update(pool, batch);
  second.Update(pool, batch);
  first.Update(pool, batch);
  EXPECT_TRUE(base.last_metrics().actor_updated);
  EXPECT_FALSE(SameBytes(base.critics().params(), second.critics().params()));
  EXPECT_EQ(base.last_metrics().actor_loss, second.last_metrics().actor_loss);
  EXPECT_TRUE(SameBytes(base.actor().adam_state().m, second.actor().adam_state().m));
  EXPECT_TRUE(SameBytes(base.actor().params(), second.actor().params()));
  EXPECT_NE(base.last_metrics().actor_loss, first.last_metrics().actor_loss);
  EXPECT_FALSE(SameBytes(base.actor().params(), first.actor().params()));
}

// μ = tanh(o) without PAC's ±0.9999 clamp: scale the last layer up so |tanh(o)| > 0.9999.
TEST(Td3Eval, ActEvalIsTanhWithoutClamp) {
  const Td3Case c = SmallTd3();
  const Model md(c);
  core::ThreadPool pool(1);
  Td3 agent(c, Dims(c, 1, 4, kSeed));
  const kernels::EnsembleMlpShape& shape = agent.actor().mlp().shape();
  const int last = shape.num_layers - 1;
  std::span<float> p = agent.actor().params();
  for (int64_t i = shape.WeightOffset(last, 0); i < shape.BiasOffset(last, 0); ++i) p[i] *= 200;
  const std::vector<float> obs = RandomObs(4, 11);
  std::vector<float> actions(4 * kAct);
  agent.ActEval(pool, {obs.data(), 4, kObs}, {actions.data(), 4, kAct});
  const Vec expected = md.Mu(ToDouble(agent.actor().params()), obs.data(), 4);
  ExpectClose(actions, expected, 1e-6, 0, "tanh(mu)");
  float max_abs = 0;
  for (float a : actions) max_abs = std::max(max_abs, std::abs(a));
  EXPECT_GT(max_abs, 0.99991f);
  // Deterministic: again the same bytes, and BeginEvaluation changes nothing.
  std::vector<float> again(4 * kAct);
  agent.BeginEvaluation(3);
  agent.ActEval(pool, {obs.data(), 4, kObs}, {again.data(), 4, kAct});
  EXPECT_TRUE(SameBytes(actions, again));
}

// ---------------------------------------------------------------------------------------------
// 2: acting.

TEST(Td3Act, ClippedMuPlusNoiseFromEachEnvsPolicyNoiseStream) {
  const Td3Case c = SmallTd3();
  const Model md(c);
  constexpr int kEnvs = 3;
  core::ThreadPool pool(1);
  Td3 agent(c, Dims(c, kEnvs, 2, kSeed));
  // A larger last layer puts μ near ±1 so that the ±1 clip matters.
  const kernels::EnsembleMlpShape& shape = agent.actor().mlp().shape();
  const int last = shape.num_layers - 1;
  std::span<float> p = agent.actor().params();
  for (int64_t i = shape.WeightOffset(last, 0); i < shape.BiasOffset(last, 0); ++i) p[i] *= 6;
  std::vector<core::RngStream> noise;
  for (int i = 0; i < kEnvs; ++i) noise.emplace_back(kSeed, StreamPurpose::kPolicyNoise, i);
  int clipped = 0;
  for (int st = 0; st < 6; ++st) {
    if (st == 2) agent.Update(pool, MakeBatch(c.batch_size, 8));  // updates touch no env stream
    if (st == 3) {
      const std::vector<float> e = RandomObs(2, 9);
      std::vector<float> ea(2 * kAct);
      agent.ActEval(pool, {e.data(), 2, kObs}, {ea.data(), 2, kAct});
    }
    const std::vector<float> obs = RandomObs(kEnvs, 900 + st);
    const std::vector<uint8_t> starts(kEnvs, st == 0 ? 1 : 0);
    std::vector<float> actions(kEnvs * kAct);
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    const Vec mu = md.Mu(ToDouble(agent.actor().params()), obs.data(), kEnvs);
    for (int i = 0; i < kEnvs; ++i) {
      std::vector<float> eps(kAct);
      kernels::FillStandardNormal(noise[i], eps);
      for (int j = 0; j < kAct; ++j) {
        const double raw = mu[i * kAct + j] + c.exploration_noise * eps[j];
        clipped += std::abs(raw) > 1;
        EXPECT_NEAR(actions[i * kAct + j], std::clamp(raw, -1.0, 1.0), 1e-5)
            << "env " << i << " step " << st;
      }
    }
  }
  EXPECT_GT(clipped, 0);
}

// ---------------------------------------------------------------------------------------------
// 3: determinism.

struct AgentRun {
  std::vector<float> critic, target, actor, actor_target, actions;
  std::vector<double> metrics;
};

AgentRun RunAgent(const Td3Case& c, int threads, uint64_t seed) {
  core::ThreadPool pool(threads);
  constexpr int kEnvs = 3;
  Td3 agent(c, Dims(c, kEnvs, 4, seed));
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

TEST(Td3Determinism, ThreadCountDoesNotChangeAnything) {
  Td3Case c = SmallTd3(160);  // B >= 128: the kernels split rows over threads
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

// ---------------------------------------------------------------------------------------------
// 4: checkpoints.

TEST(Td3Checkpoint, LoadedAgentContinuesExactly) {
  Td3Case c = SmallTd3(7);
  c.policy_delay = 3;
  core::ThreadPool pool(2);
  constexpr int kEnvs = 3;
  const auto path =
      std::filesystem::temp_directory_path() / fmt::format("td3_agent_{}.pbac", ::getpid());
  const auto step = [&](Td3& agent, int u, std::vector<float>& trace) {
    const std::vector<float> obs = RandomObs(kEnvs, 40 + u);
    std::vector<float> actions(kEnvs * kAct), eval(4 * kAct);
    const std::vector<uint8_t> starts = {uint8_t(u % 4 == 0), 0, uint8_t(u % 3 == 0)};
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    for (const Metric& m : agent.Update(pool, MakeBatch(c.batch_size, 60 + u))) {
      trace.push_back(static_cast<float>(m.value));
    }
    const std::vector<float> eval_obs = RandomObs(4, 90 + u);
    agent.ActEval(pool, {eval_obs.data(), 4, kObs}, {eval.data(), 4, kAct});
    trace.insert(trace.end(), actions.begin(), actions.end());
    trace.insert(trace.end(), eval.begin(), eval.end());
  };
  Td3 saved(c, Dims(c, kEnvs, 4, kSeed));
  std::vector<float> ignored;
  for (int u = 0; u < 7; ++u) step(saved, u, ignored);  // next update (7) is no actor step
  {
    core::CheckpointWriter w;
    saved.SaveState(w, "agent");
    w.Commit(path);
  }
  Td3 loaded(c, Dims(c, kEnvs, 4, kSeed));
  loaded.LoadState(core::CheckpointReader::Open(path), "agent");
  EXPECT_EQ(loaded.num_updates(), 7);
  EXPECT_TRUE(SameBytes(saved.actor().target_params(), loaded.actor().target_params()));
  std::vector<float> trace_saved, trace_loaded;
  for (int u = 7; u < 12; ++u) {
    step(saved, u, trace_saved);
    step(loaded, u, trace_loaded);
    EXPECT_EQ(saved.last_metrics().actor_loss, loaded.last_metrics().actor_loss) << u;
  }
  EXPECT_TRUE(SameBytes(trace_saved, trace_loaded));
  EXPECT_TRUE(SameBytes(saved.critics().params(), loaded.critics().params()));
  EXPECT_TRUE(SameBytes(saved.critics().target_params(), loaded.critics().target_params()));
  EXPECT_TRUE(SameBytes(saved.actor().params(), loaded.actor().params()));
  EXPECT_TRUE(SameBytes(saved.actor().target_params(), loaded.actor().target_params()));
  Td3 fresh(c, Dims(c, kEnvs, 4, kSeed));
  std::vector<float> trace_fresh;
  for (int u = 7; u < 12; ++u) step(fresh, u, trace_fresh);
  EXPECT_FALSE(SameBytes(trace_saved, trace_fresh));
  std::filesystem::remove(path);
}

// ---------------------------------------------------------------------------------------------
// 5: divergence.

TEST(Td3Divergence, NonFiniteRewardThrowsNumerical) {
  const Td3Case c = SmallTd3();
  ExpectNonFiniteRewardDiverges([&] { return Td3(c, Dims(c, 1, 1, kSeed)); },
                                [&](uint64_t salt) { return MakeBatch(c.batch_size, salt); },
                                "critic loss");
}

// ---------------------------------------------------------------------------------------------
// 6: config validation.

struct BadCase {
  const char* key;
  std::function<void(Td3Case&)> set;
};

TEST(Td3ConfigValidation, BadValuesThrowUsageNamingARegisteredKey) {
  const std::vector<BadCase> cases = {
      {"model.num_critics", [](Td3Case& c) { c.num_critics = 0; }},
      {"model.policy_delay", [](Td3Case& c) { c.policy_delay = 0; }},
      {"model.exploration_noise", [](Td3Case& c) { c.exploration_noise = -0.1; }},
      {"model.target_noise", [](Td3Case& c) { c.target_noise = std::nan(""); }},
      {"model.target_noise_clip", [](Td3Case& c) { c.target_noise_clip = INFINITY; }},
      {"training.gamma", [](Td3Case& c) { c.gamma = 1.0; }},
      {"training.tau", [](Td3Case& c) { c.tau = 0.0; }},
      {"model.actor_lr", [](Td3Case& c) { c.actor_lr = 0; }},
      {"model.critic_lr", [](Td3Case& c) { c.critic_lr = std::nan(""); }},
      {"model.actor_hidden_dim", [](Td3Case& c) { c.actor_network.hidden_dim = 0; }},
      {"model.critic_num_layers", [](Td3Case& c) { c.critic_network.num_layers = 0; }},
  };
  Td3Config registered;
  core::Settings settings;
  RegisterSettings(settings, registered);
  const std::vector<std::string> keys = settings.Keys();
  for (const BadCase& bad : cases) {
    SCOPED_TRACE(bad.key);
    EXPECT_NE(std::find(keys.begin(), keys.end(), bad.key), keys.end()) << "not registered";
    Td3Case c = SmallTd3();
    bad.set(c);
    try {
      Td3 agent(c, Dims(c, 1, 1, kSeed));
      ADD_FAILURE() << "no error";
    } catch (const core::Error& e) {
      EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
      EXPECT_TRUE(Contains(e.what(), std::string(bad.key) + " = ")) << e.what();
    }
  }
  Td3Case ok = SmallTd3();
  ok.exploration_noise = ok.target_noise = ok.target_noise_clip = 0;
  ok.gamma = 0;
  ok.tau = 1;
  EXPECT_NO_THROW(Td3(ok, Dims(ok, 1, 1, kSeed)));
  try {
    Td3 agent(SmallTd3(), Dims(SmallTd3(), 0, 1, kSeed));
    ADD_FAILURE() << "no error for 0 envs";
  } catch (const core::Error& e) {
    EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
    EXPECT_TRUE(Contains(e.what(), "env.num_envs = 0")) << e.what();
  }
}

}  // namespace
}  // namespace pbac::agents
