// agents/bootdqnp.h: BootDQN-P (algorithms.md §6), checked against independent double-precision
// computations:
// - the randomized priors Q_k = f_k + β p_k in ForwardForLoss, TargetQ, TargetQPerCritic and
//   PolicyQ of the agent's critics;
// - the update: per-critic targets at each critic's own head's action μ_k(s') (clamped tanh of
//   actor unit k·A + j), the bootstrap mask from (seed, kBootstrapMask, 0), the masked loss over
//   K·B, the critic gradient (reference backward) and Adam with the prior frozen; the actor loss
//   −(1/KB) Σ Q_k(s, μ_k(s)) through the updated critics and priors, its gradient by central
//   differences, Adam; Polyak; independent target init;
// - acting with the head schedule, evaluation as the mean of the heads, thread-count
//   determinism, checkpoints.
#include "agents/bootdqnp.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/checkpoint_file.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "kernels/ensemble_mlp.h"
#include "kernels/pbac_loss.h"
#include "tests/agents/agent_reference.h"

namespace pbac::agents {
namespace {

using core::StreamPurpose;
using kernels::Activation;
using kernels::InputMode;
using namespace test;  // the shared references (agent_reference.h)

constexpr int kObs = 3;
constexpr int kAct = 2;
constexpr uint64_t kSeed = 11235813;

SampledBatch MakeBatch(int B, uint64_t salt) { return test::MakeBatch(B, kObs, kAct, salt); }
std::vector<float> RandomObs(int rows, uint64_t salt) { return test::RandomObs(rows, kObs, salt); }

using BootDqnPCase = test::WithBatch<BootDqnPConfig, 6>;

// Tiny networks; β, κ, γ, τ and the learning rates off their defaults so each one is visible.
BootDqnPCase SmallBoot(int K = 3, int B = 6) {
  BootDqnPCase c;
  c.num_critics = K;
  c.batch_size = B;
  c.prior_scale = 1.7;
  c.bootstrap_rate = 0.3;
  c.posterior_sampling_rate = 3;
  c.gamma = 0.9;
  c.tau = 0.3;
  c.actor_lr = 2e-3;
  c.critic_lr = 1e-3;
  c.actor_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kCrelu,
                     .layer_norm = true};
  c.critic_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kRelu,
                      .layer_norm = false};
  return c;
}

AgentDims Dims(const BootDqnPCase& c, int envs, int eval_rows, uint64_t seed) {
  return test::DimsFor(c, kObs, kAct, envs, eval_rows, seed);
}

struct Model {
  BootDqnPConfig c;
  int S = kObs, A = kAct, K = 0;
  kernels::EnsembleMlpShape actor_shape, critic_shape;
  explicit Model(const BootDqnPConfig& config) : c(config), K(config.num_critics) {
    actor_shape = config.actor_network.Shape(1, S, K * A);
    critic_shape = config.critic_network.Shape(K, S + A, 1);
  }
  // μ_k(s) = clamp(tanh(o_{kA + j}), ±0.9999): [rows x K x A] (the actor's layout).
  Vec Heads(const Vec& actor, const float* obs, int rows) const {
    Vec out = RefForward(actor_shape, actor, Vec(obs, obs + size_t(rows) * S), InputMode::kShared,
                         rows);
    for (double& o : out) o = std::clamp(std::tanh(o), -0.9999, 0.9999);
    return out;
  }
  // [rows x K x A] -> [K x rows x A].
  Vec CriticMajor(const Vec& heads, int rows) const {
    Vec out(heads.size());
    for (int b = 0; b < rows; ++b) {
      for (int k = 0; k < K; ++k) {
        for (int j = 0; j < A; ++j) {
          out[(size_t(k) * rows + b) * A + j] = heads[(size_t(b) * K + k) * A + j];
        }
      }
    }
    return out;
  }
  // (f + β p) [K x B]; actions [B x A] shared, or [K x B x A] per critic.
  Vec Q(const Vec& params, const Vec& prior, const float* obs, const Vec& actions, int B,
        bool per_critic) const {
    const Vec x = ConcatInput(obs, actions, B, per_critic ? K : 1, S, A);
    const InputMode mode = per_critic ? InputMode::kPerMember : InputMode::kShared;
    Vec q = RefForward(critic_shape, params, x, mode, B);
    const Vec p = RefForward(critic_shape, prior, x, mode, B);
    for (size_t i = 0; i < q.size(); ++i) q[i] += c.prior_scale * p[i];
    return q;
  }
};

// ---------------------------------------------------------------------------------------------
// 1: the priors.

TEST(BootDqnPPriors, EveryCriticPassAddsBetaTimesThePrior) {
  const BootDqnPCase c = SmallBoot(3, 5);
  const Model md(c);
  core::ThreadPool pool(1);
  BootDqnP agent(c, Dims(c, 1, 1, kSeed));
  CriticEnsemble& critics = agent.critics();
  ASSERT_EQ(critics.prior_params().size(), critics.params().size());
  EXPECT_FALSE(SameBytes(critics.prior_params(), critics.params()));
  EXPECT_FALSE(SameBytes(critics.prior_params(), critics.target_params()));
  const Vec online = ToDouble(critics.params()), target = ToDouble(critics.target_params());
  const Vec prior = ToDouble(critics.prior_params());
  const SampledBatch batch = MakeBatch(5, 3);
  const int B = 5, K = 3;
  const Vec a = ToDouble(batch.action);
  // The prior term alone, for contrast: β p must be visible.
  const Vec p_only = RefForward(md.critic_shape, prior, ConcatInput(batch.obs.data(), a, B, 1, kObs, kAct),
                                InputMode::kShared, B);
  EXPECT_GT(c.prior_scale * MaxAbs(p_only), 1e-2);

  std::vector<float> q(K * B);
  critics.ForwardForLoss(pool, batch.obs_view(), batch.action_view(), q.data());
  ExpectClose(q, md.Q(online, prior, batch.obs.data(), a, B, false), 1e-6, 1e-5, "ForwardForLoss");
  critics.TargetQ(pool, batch.next_obs_view(), batch.action_view(), q.data());
  ExpectClose(q, md.Q(target, prior, batch.next_obs.data(), a, B, false), 1e-6, 1e-5, "TargetQ");

  // Per-critic actions [K x B x A].
  core::RngStream rng(kSeed, StreamPurpose::kTest, 3);
  std::vector<float> per(size_t(K) * B * kAct);
  for (float& x : per) x = static_cast<float>(rng.Uniform(-0.9, 0.9));
  const Vec per_d = ToDouble(per);
  const kernels::MemberRowLayout critic_major = kernels::MemberRowLayout::MemberMajor(B, kAct);
  critics.TargetQPerCritic(pool, batch.next_obs_view(), per.data(), critic_major, q.data());
  ExpectClose(q, md.Q(target, prior, batch.next_obs.data(), per_d, B, true), 1e-6, 1e-5,
              "TargetQPerCritic");
  critics.PolicyQPerCritic(pool, batch.obs_view(), per.data(), critic_major, q.data());
  ExpectClose(q, md.Q(online, prior, batch.obs.data(), per_d, B, true), 1e-6, 1e-5, "PolicyQ");
  // dQ/da includes the prior's: d(Σ_kb Q_k)/da by central differences of the reference.
  std::vector<float> dq(size_t(K) * B, 1.0f), d_a(per.size());
  critics.PolicyActionGrad(pool, dq.data(), d_a.data());
  const Vec g = CentralDifferences(
      [&](const Vec& act) {
        double s = 0;
        for (double v : md.Q(online, prior, batch.obs.data(), act, B, true)) s += v;
        return s;
      },
      per_d, 1e-6);
  ExpectClose(d_a, g, 1e-4 * MaxAbs(g), 1e-3, "dQ/da with prior");

  // The same actions where a multi-head actor puts them ([B x K x A]): the same bytes, read and
  // written back through the layout.
  std::vector<float> heads(per.size()), q_heads(q.size()), d_heads(per.size());
  for (int k = 0; k < K; ++k) {
    for (int b = 0; b < B; ++b) {
      std::copy_n(&per[(size_t(k) * B + b) * kAct], kAct, &heads[(size_t(b) * K + k) * kAct]);
    }
  }
  const kernels::MemberRowLayout head_major = kernels::MemberRowLayout::RowMajor(K, kAct);
  critics.PolicyQPerCritic(pool, batch.obs_view(), heads.data(), head_major, q_heads.data());
  critics.PolicyQPerCritic(pool, batch.obs_view(), per.data(), critic_major, q.data());
  EXPECT_TRUE(SameBytes(q_heads, q));
  critics.PolicyActionGrad(pool, dq.data(), d_a.data());
  critics.PolicyQPerCritic(pool, batch.obs_view(), heads.data(), head_major, q_heads.data());
  critics.PolicyActionGrad(pool, dq.data(), d_heads.data());
  for (int k = 0; k < K; ++k) {
    for (int b = 0; b < B; ++b) {
      for (int j = 0; j < kAct; ++j) {
        ASSERT_EQ(d_heads[(size_t(b) * K + k) * kAct + j], d_a[(size_t(k) * B + b) * kAct + j]);
      }
    }
  }
  // All K critics at one member's [B x A] actions: the member's gradient is the sum of theirs,
  // in critic order.
  std::vector<float> copies(per.size()), d_member(size_t(B) * kAct);
  for (int k = 0; k < K; ++k) std::copy_n(per.begin(), B * kAct, &copies[size_t(k) * B * kAct]);
  critics.PolicyQPerCritic(pool, batch.obs_view(), copies.data(), critic_major, q.data());
  critics.PolicyActionGrad(pool, dq.data(), d_a.data());
  critics.PolicyQPerCritic(pool, batch.obs_view(), per.data(),
                           kernels::MemberRowLayout::Grouped(B, kAct, K), q_heads.data());
  EXPECT_TRUE(SameBytes(q_heads, q));
  critics.PolicyActionGrad(pool, dq.data(), d_member.data());
  for (size_t x = 0; x < d_member.size(); ++x) {
    float sum = d_a[x];
    for (int k = 1; k < K; ++k) sum += d_a[size_t(k) * B * kAct + x];
    ASSERT_EQ(d_member[x], sum) << x;
  }
}

TEST(BootDqnPPriors, TargetsStartIndependentByDefault) {
  BootDqnPCase c = SmallBoot();
  ASSERT_EQ(BootDqnPConfig{}.target_init, TargetInit::kIndependent);
  BootDqnP independent(c, Dims(c, 1, 1, kSeed));
  EXPECT_FALSE(SameBytes(independent.critics().params(), independent.critics().target_params()));
  c.target_init = TargetInit::kCopy;
  BootDqnP copy(c, Dims(c, 1, 1, kSeed));
  EXPECT_TRUE(SameBytes(copy.critics().params(), copy.critics().target_params()));
  EXPECT_TRUE(SameBytes(copy.critics().params(), independent.critics().params()));
}

// ---------------------------------------------------------------------------------------------
// 2: the update.

void CheckedUpdate(BootDqnP& agent, core::ThreadPool& pool, const SampledBatch& batch,
                   uint64_t seed) {
  const BootDqnPConfig& c = agent.config();
  const Model md(c);
  const int B = static_cast<int>(batch.batch_size), K = md.K;
  const double KB = double(K) * B;
  const int64_t t = agent.num_updates();
  SCOPED_TRACE("update " + std::to_string(t));
  const Vec critic = ToDouble(agent.critics().params());
  const Vec target = ToDouble(agent.critics().target_params());
  const std::vector<float> prior_f = Copy(agent.critics().prior_params());
  const Vec prior = ToDouble(prior_f);
  const Vec actor = ToDouble(agent.actor().params());
  Vec cm = ToDouble(agent.critics().adam_state().m), cv = ToDouble(agent.critics().adam_state().v);
  const Vec am_old = ToDouble(agent.actor().adam_state().m);
  Vec am = am_old, av = ToDouble(agent.actor().adam_state().v);
  const int64_t critic_step = agent.critics().adam_state().step;
  const int64_t actor_step = agent.actor().adam_state().step;

  // (1) per-critic targets at each head's action.
  const Vec next_a = md.CriticMajor(md.Heads(actor, batch.next_obs.data(), B), B);
  const Vec q_next = md.Q(target, prior, batch.next_obs.data(), next_a, B, true);
  Vec y(size_t(K) * B);
  for (int k = 0; k < K; ++k) {
    for (int b = 0; b < B; ++b) {
      y[size_t(k) * B + b] = double{batch.reward[b]} +
                             c.gamma * (batch.terminated[b] ? 0.0 : 1.0) * q_next[size_t(k) * B + b];
    }
  }
  // (2) the mask and the masked loss.
  std::vector<uint8_t> mask(size_t(K) * B);
  kernels::DrawBootstrapMask({{seed, StreamPurpose::kBootstrapMask, 0}, uint64_t(t),
                              c.bootstrap_rate},
                             {mask.data(), K, B});
  const Vec a = ToDouble(batch.action);
  const Vec q = md.Q(critic, prior, batch.obs.data(), a, B, false);
  double loss = 0;
  int kept = 0;
  Vec dq(size_t(K) * B);
  for (size_t i = 0; i < dq.size(); ++i) {
    const double d = q[i] - y[i];
    loss += mask[i] * d * d / KB;
    dq[i] = mask[i] * 2 * d / KB;
    kept += mask[i];
  }
  const Vec grad = RefParamGrad(md.critic_shape, critic,
                                ConcatInput(batch.obs.data(), a, B, 1, md.S, md.A),
                                InputMode::kShared, B, dq);
  Vec critic_after = critic;
  AdamDouble({.lr = c.critic_lr}, critic_step + 1, critic_after, cm, cv, grad);

  const std::span<const Metric> metrics = agent.Update(pool, batch);
  const BootDqnPUpdateMetrics m = agent.last_metrics();

  const std::span<const uint8_t> got = agent.last_mask();
  EXPECT_EQ(std::vector<uint8_t>(got.begin(), got.end()), mask);
  EXPECT_NEAR(m.target_mean, MeanOf(y), 1e-5 * std::max(1.0, std::abs(MeanOf(y))));
  EXPECT_NEAR(m.q_mean, MeanOf(q), 1e-5 * std::max(1.0, std::abs(MeanOf(q))));
  EXPECT_NEAR(m.critic_loss, loss, 2e-5 * std::max(1.0, loss));
  EXPECT_EQ(m.mask_fraction, kept / KB);
  ExpectClose(agent.critics().grads(), grad, 2e-5 * MaxAbs(grad), 1e-4, "critic grad");
  ExpectClose(agent.critics().params(), critic_after, 1e-7, 1e-5, "critic params after Adam");
  EXPECT_TRUE(SameBytes(agent.critics().prior_params(), prior_f)) << "the prior is frozen";

  // (3) the actor through the updated critics and the priors.
  const Vec critic_post = ToDouble(agent.critics().params());
  const auto actor_loss = [&](const Vec& theta) {
    const Vec heads = md.CriticMajor(md.Heads(theta, batch.obs.data(), B), B);
    double l = 0;
    for (double v : md.Q(critic_post, prior, batch.obs.data(), heads, B, true)) l -= v;
    return l / KB;
  };
  const double ref_actor_loss = actor_loss(actor);
  EXPECT_NEAR(m.actor_loss, ref_actor_loss, 2e-5 * std::max(1.0, std::abs(ref_actor_loss)));
  const Vec g_fd = CentralDifferences(actor_loss, actor, 1e-6);
  EXPECT_GT(MaxAbs(g_fd), 1e-3);
  ExpectClose(GradFromAdamMoment(agent.actor().adam_state().m, am_old), g_fd,
              1e-4 * MaxAbs(g_fd), 1e-3, "actor grad vs finite differences");
  EXPECT_EQ(agent.actor().adam_state().step, actor_step + 1);
  Vec actor_after = actor;
  AdamDouble({.lr = c.actor_lr}, actor_step + 1, actor_after, am, av, g_fd);
  ExpectClose(agent.actor().params(), actor_after, 1e-7, 1e-5, "actor params after Adam");

  // (4) Polyak.
  ExpectClose(agent.critics().target_params(), Polyak(target, agent.critics().params(), c.tau),
              1e-7, 1e-6, "targets after Polyak");

  const std::vector<std::string> names = {"critic_loss", "actor_loss", "qf_mean", "target_mean",
                                          "mask_fraction"};
  EXPECT_EQ(agent.MetricNames(), names);
  const std::vector<double> values = {m.critic_loss, m.actor_loss, m.q_mean, m.target_mean,
                                      m.mask_fraction};
  ASSERT_EQ(metrics.size(), names.size());
  for (size_t i = 0; i < names.size(); ++i) EXPECT_EQ(metrics[i].value, values[i]) << names[i];
}

void RunCheckedUpdates(const BootDqnPCase& c, uint64_t seed, int updates) {
  core::ThreadPool pool(1);
  BootDqnP agent(c, Dims(c, 2, 3, seed));
  int masked = 0;
  for (int u = 0; u < updates; ++u) {
    CheckedUpdate(agent, pool, MakeBatch(c.batch_size, 500 + u), seed);
    if (::testing::Test::HasFailure()) return;
    for (uint8_t x : agent.last_mask()) masked += x == 0;
  }
  EXPECT_GT(masked, 0);  // the mask really masks
}

TEST(BootDqnPUpdate, MatchesReference) { RunCheckedUpdates(SmallBoot(3, 6), kSeed, 2); }

TEST(BootDqnPUpdate, FourCriticsOtherNetworksCopiedTargets) {
  BootDqnPCase c = SmallBoot(4, 5);
  c.target_init = TargetInit::kCopy;
  c.prior_scale = 0.8;
  c.actor_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kRelu,
                     .layer_norm = false};
  c.critic_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kCrelu,
                      .layer_norm = true};
  RunCheckedUpdates(c, kSeed + 1, 3);
}

TEST(BootDqnPUpdate, PriorScaleChangesTheUpdate) {
  BootDqnPCase c = SmallBoot(), other = c;
  other.prior_scale = 3.0;
  core::ThreadPool pool(1);
  BootDqnP a(c, Dims(c, 1, 1, kSeed)), b(other, Dims(other, 1, 1, kSeed));
  EXPECT_TRUE(SameBytes(a.critics().prior_params(), b.critics().prior_params()));
  const SampledBatch batch = MakeBatch(c.batch_size, 9);
  a.Update(pool, batch);
  b.Update(pool, batch);
  EXPECT_NE(a.last_metrics().q_mean, b.last_metrics().q_mean);
  EXPECT_FALSE(SameBytes(a.actor().params(), b.actor().params()));
}

// ---------------------------------------------------------------------------------------------
// 3: acting and evaluation.

TEST(BootDqnPAct, ActiveHeadFromTheScheduleActsDeterministically) {
  const BootDqnPCase c = SmallBoot(3, 6);  // psr 3
  const Model md(c);
  constexpr int kEnvs = 3;
  core::ThreadPool pool(1);
  BootDqnP agent(c, Dims(c, kEnvs, 2, kSeed));
  // The schedule written out: env i's stream (seed, kHeadSchedule, i); a draw at episode starts
  // and when the env's counter is a multiple of psr.
  std::vector<core::RngStream> streams;
  for (int i = 0; i < kEnvs; ++i) streams.emplace_back(kSeed, StreamPurpose::kHeadSchedule, i);
  std::vector<int64_t> counter(kEnvs, 0);
  std::vector<int> head(kEnvs, 0);
  std::set<int> seen;
  for (int st = 0; st < 10; ++st) {
    if (st == 4) agent.Update(pool, MakeBatch(c.batch_size, 8));
    const std::vector<uint8_t> starts = {uint8_t(st == 0), uint8_t(st == 0 || st == 5),
                                         uint8_t(st % 2 == 0)};
    for (int i = 0; i < kEnvs; ++i) {
      if (starts[i] || counter[i] % c.posterior_sampling_rate == 0) {
        head[i] = static_cast<int>(streams[i].UniformInt(c.num_critics));
      }
      ++counter[i];
    }
    const std::vector<float> obs = RandomObs(kEnvs, 300 + st);
    std::vector<float> actions(kEnvs * kAct);
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    const Vec heads = md.Heads(ToDouble(agent.actor().params()), obs.data(), kEnvs);
    for (int i = 0; i < kEnvs; ++i) {
      EXPECT_EQ(agent.head_schedule().active_head(i), head[i]) << "env " << i << " step " << st;
      seen.insert(head[i]);
      for (int j = 0; j < kAct; ++j) {
        EXPECT_NEAR(actions[i * kAct + j], heads[(size_t(i) * c.num_critics + head[i]) * kAct + j],
                    1e-6)
            << "env " << i << " step " << st;
      }
    }
  }
  EXPECT_GT(seen.size(), 1u);
}

TEST(BootDqnPEval, MeanOverHeads) {
  const BootDqnPCase c = SmallBoot(4, 6);
  const Model md(c);
  core::ThreadPool pool(1);
  BootDqnP agent(c, Dims(c, 1, 4, kSeed));
  agent.Update(pool, MakeBatch(c.batch_size, 2));
  const std::vector<float> obs = RandomObs(4, 21);
  std::vector<float> actions(4 * kAct);
  agent.ActEval(pool, {obs.data(), 4, kObs}, {actions.data(), 4, kAct});
  const Vec heads = md.Heads(ToDouble(agent.actor().params()), obs.data(), 4);
  Vec expected(4 * kAct, 0.0);
  for (int r = 0; r < 4; ++r) {
    for (int k = 0; k < c.num_critics; ++k) {
      for (int j = 0; j < kAct; ++j) {
        expected[r * kAct + j] += heads[(size_t(r) * c.num_critics + k) * kAct + j] / c.num_critics;
      }
    }
  }
  ExpectClose(actions, expected, 1e-6, 0, "mean of heads");
  // Not any single head.
  EXPECT_GT(std::abs(actions[0] - heads[0]), 1e-4);
}

// ---------------------------------------------------------------------------------------------
// 4: determinism and checkpoints.

struct AgentRun {
  std::vector<float> critic, target, actor, actions;
  std::vector<double> metrics;
  std::vector<uint8_t> masks;
};

AgentRun RunAgent(const BootDqnPCase& c, int threads, uint64_t seed) {
  core::ThreadPool pool(threads);
  constexpr int kEnvs = 3;
  BootDqnP agent(c, Dims(c, kEnvs, 4, seed));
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
  return run;
}

TEST(BootDqnPDeterminism, ThreadCountDoesNotChangeAnything) {
  BootDqnPCase c = SmallBoot(3, 160);  // B >= 128: the kernels split rows over threads
  c.actor_network.hidden_dim = 16;
  c.critic_network.hidden_dim = 16;
  const AgentRun one = RunAgent(c, 1, kSeed);
  for (int threads : {2, 3}) {
    SCOPED_TRACE("threads " + std::to_string(threads));
    const AgentRun other = RunAgent(c, threads, kSeed);
    EXPECT_TRUE(SameBytes(one.critic, other.critic));
    EXPECT_TRUE(SameBytes(one.target, other.target));
    EXPECT_TRUE(SameBytes(one.actor, other.actor));
    EXPECT_TRUE(SameBytes(one.actions, other.actions));
    EXPECT_EQ(one.masks, other.masks);
    ASSERT_EQ(one.metrics.size(), other.metrics.size());
    EXPECT_EQ(std::memcmp(one.metrics.data(), other.metrics.data(),
                          one.metrics.size() * sizeof(double)),
              0);
  }
  const AgentRun seed2 = RunAgent(c, 1, kSeed + 1);
  EXPECT_FALSE(SameBytes(one.critic, seed2.critic));
  EXPECT_FALSE(SameBytes(one.actions, seed2.actions));
}

TEST(BootDqnPCheckpoint, LoadedAgentContinuesExactly) {
  const BootDqnPCase c = SmallBoot(3, 7);
  core::ThreadPool pool(2);
  constexpr int kEnvs = 3;
  const auto path =
      std::filesystem::temp_directory_path() / fmt::format("bootdqnp_agent_{}.pbac", ::getpid());
  const auto step = [&](BootDqnP& agent, int u, std::vector<float>& trace) {
    const std::vector<float> obs = RandomObs(kEnvs, 40 + u);
    std::vector<float> actions(kEnvs * kAct), eval(4 * kAct);
    const std::vector<uint8_t> starts = {uint8_t(u % 4 == 0), 0, uint8_t(u % 3 == 0)};
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    for (const Metric& m : agent.Update(pool, MakeBatch(c.batch_size, 60 + u))) {
      trace.push_back(static_cast<float>(m.value));
    }
    for (int i = 0; i < kEnvs; ++i) {
      trace.push_back(static_cast<float>(agent.head_schedule().active_head(i)));
    }
    const std::vector<float> eval_obs = RandomObs(4, 90 + u);
    agent.ActEval(pool, {eval_obs.data(), 4, kObs}, {eval.data(), 4, kAct});
    trace.insert(trace.end(), actions.begin(), actions.end());
    trace.insert(trace.end(), eval.begin(), eval.end());
  };
  BootDqnP saved(c, Dims(c, kEnvs, 4, kSeed));
  std::vector<float> ignored;
  for (int u = 0; u < 7; ++u) step(saved, u, ignored);  // mid-psr for envs 1 and 2
  {
    core::CheckpointWriter w;
    saved.SaveState(w, "agent");
    w.Commit(path);
  }
  BootDqnP loaded(c, Dims(c, kEnvs, 4, kSeed));
  loaded.LoadState(core::CheckpointReader::Open(path), "agent");
  EXPECT_EQ(loaded.num_updates(), 7);
  std::vector<float> trace_saved, trace_loaded;
  for (int u = 7; u < 12; ++u) {
    step(saved, u, trace_saved);
    step(loaded, u, trace_loaded);
  }
  EXPECT_TRUE(SameBytes(trace_saved, trace_loaded));
  EXPECT_TRUE(SameBytes(saved.critics().params(), loaded.critics().params()));
  EXPECT_TRUE(SameBytes(saved.critics().target_params(), loaded.critics().target_params()));
  EXPECT_TRUE(SameBytes(saved.critics().prior_params(), loaded.critics().prior_params()));
  EXPECT_TRUE(SameBytes(saved.actor().params(), loaded.actor().params()));
  BootDqnP fresh(c, Dims(c, kEnvs, 4, kSeed));
  std::vector<float> trace_fresh;
  for (int u = 7; u < 12; ++u) step(fresh, u, trace_fresh);
  EXPECT_FALSE(SameBytes(trace_saved, trace_fresh));
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace pbac::agents
