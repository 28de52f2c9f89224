// agents/sac.h and agents/redq.h: SAC's and REDQ's update on tiny synthetic batches, checked
// against independent double-precision computations (algorithms.md §3, §4, §1.2a, §1.7):
// - Bellman target (min over all critics, or over the REDQ members drawn from (seed,
//   kMemberDraw, 0)), critic loss Σ_k mean_b (Q_k − y)², the critic gradient through
//   kernels::ref::EnsembleBackward<double> and the torch-style Adam step;
// - actor loss through the updated critics (min or mean over critics), its gradient by central
//   finite differences (double), the actor's Adam step; α loss and the log α Adam step; Polyak;
// - policy_delay, evaluation (tanh(μ), mean of 100 samples from evaluation-keyed streams),
//   per-env acting noise, thread-count determinism, checkpoints, divergence, config validation.
#include "agents/sac.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <functional>
#include <numeric>
#include <set>
#include <span>
#include <string>
#include <tuple>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "agents/redq.h"
#include "agents/registry.h"
#include "core/checkpoint_file.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "core/settings.h"
#include "kernels/ensemble_mlp.h"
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
constexpr uint64_t kSeed = 987654321;

SampledBatch MakeBatch(int B, uint64_t salt) { return test::MakeBatch(B, kObs, kAct, salt); }
std::vector<float> RandomObs(int rows, uint64_t salt) { return test::RandomObs(rows, kObs, salt); }

using SacCase = test::WithBatch<SacConfig, 6>;

// Tiny networks; γ, τ, α and the three learning rates off their defaults (and distinct) so each
// one is visible.
SacCase SmallSac(int B = 6) {
  SacCase c;
  c.batch_size = B;
  c.gamma = 0.9;
  c.tau = 0.3;
  c.init_alpha = 0.6;
  c.actor_lr = 2e-3;
  c.critic_lr = 1e-3;
  c.alpha_lr = 1e-2;
  c.actor_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kRelu,
                     .layer_norm = false};
  c.critic_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kCrelu,
                      .layer_norm = true};
  return c;
}

// REDQ's switches (RedqConfig) with SmallSac's scales: N critics, M drawn.
SacCase SmallRedq(int N = 5, int M = 2, int B = 7, int policy_delay = 1) {
  SacCase c;
  static_cast<SacConfig&>(c) = RedqConfig{};
  const SacCase small = SmallSac(B);
  c.batch_size = B;
  c.gamma = small.gamma;
  c.tau = small.tau;
  c.init_alpha = small.init_alpha;
  c.actor_lr = small.actor_lr;
  c.critic_lr = small.critic_lr;
  c.alpha_lr = small.alpha_lr;
  c.actor_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kCrelu,
                     .layer_norm = true};
  c.critic_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kRelu,
                      .layer_norm = false};
  c.num_critics = N;
  c.target_subset = M;
  c.policy_delay = policy_delay;
  return c;
}

AgentDims Dims(const SacCase& c, int envs, int eval_rows, uint64_t seed) {
  return test::DimsFor(c, kObs, kAct, envs, eval_rows, seed);
}

// ---------------------------------------------------------------------------------------------
// An independent double-precision model of the agent's networks.

struct Model {
  SacConfig c;
  int S = kObs, A = kAct, N = 0;
  kernels::EnsembleMlpShape actor_shape, critic_shape;

  explicit Model(const SacConfig& config) : c(config), N(config.num_critics) {
    actor_shape = config.actor_network.Shape(1, S, 2 * A);
    critic_shape = config.critic_network.Shape(N, S + A, 1);
  }
  // [rows x 2A]: μ then log σ.
  Vec ActorOut(const Vec& params, const float* obs, int rows) const {
    const Vec x(obs, obs + static_cast<size_t>(rows) * S);
    Vec out(static_cast<size_t>(rows) * actor_shape.out_dim);
    kernels::ref::EnsembleForward<double>(actor_shape, params.data(), x.data(),
                                          InputMode::kShared, rows, out.data());
    return out;
  }
  // a [rows x A] and log π [rows] for noise eps [rows x A].
  Vec Sample(const Vec& actor, const float* obs, int rows, const float* eps, Vec& a) const {
    const Vec out = ActorOut(actor, obs, rows);
    a.assign(static_cast<size_t>(rows) * A, 0.0);
    Vec log_pi(rows);
    for (int b = 0; b < rows; ++b) {
      log_pi[b] = SquashedSample(&out[static_cast<size_t>(b) * 2 * A], A,
                                 &eps[static_cast<size_t>(b) * A], &a[static_cast<size_t>(b) * A]);
    }
    return log_pi;
  }
  // Q [N x B] of every critic at [s_b, a_b].
  Vec CriticQ(const Vec& params, const float* obs, const Vec& actions, int B) const {
    const Vec x = ConcatInput(obs, actions, B, 1, S, A);
    Vec q(static_cast<size_t>(N) * B);
    kernels::ref::EnsembleForward<double>(critic_shape, params.data(), x.data(),
                                          InputMode::kShared, B, q.data());
    return q;
  }
};

// Everything an update reads, copied before it runs.
struct Snapshot {
  Vec critic, target, actor;
  Vec critic_m, critic_v, actor_m, actor_v;
  std::vector<float> actor_f;
  int64_t critic_step = 0, actor_step = 0;
  float log_alpha = 0;
};

Snapshot Take(Sac& agent) {
  Snapshot s;
  s.critic = ToDouble(agent.critics().params());
  s.target = ToDouble(agent.critics().target_params());
  s.actor = ToDouble(agent.actor().params());
  s.actor_f = Copy(agent.actor().params());
  s.critic_m = ToDouble(agent.critics().adam_state().m);
  s.critic_v = ToDouble(agent.critics().adam_state().v);
  s.critic_step = agent.critics().adam_state().step;
  s.actor_m = ToDouble(agent.actor().adam_state().m);
  s.actor_v = ToDouble(agent.actor().adam_state().v);
  s.actor_step = agent.actor().adam_state().step;
  s.log_alpha = agent.temperature().log_alpha()[0];
  return s;
}

// The test's model of everything that lives across updates: REDQ's member stream, log α's Adam
// moments, the last actor-step metrics.
struct CrossUpdateModel {
  explicit CrossUpdateModel(uint64_t seed) : member_rng(seed, StreamPurpose::kMemberDraw, 0) {}
  // §4: M distinct members (the first M of a partial Fisher-Yates permutation), or M draws with
  // replacement; all critics in order without a subset.
  std::vector<int> NextMembers(const SacConfig& c) {
    const int N = c.num_critics, M = c.target_subset;
    std::vector<int> members;
    if (M == 0) {
      members.resize(N);
      std::iota(members.begin(), members.end(), 0);
    } else if (c.subset_draw == SubsetDraw::kWithReplacement) {
      for (int i = 0; i < M; ++i) members.push_back(static_cast<int>(member_rng.UniformInt(N)));
    } else {
      std::vector<int> perm(N);
      std::iota(perm.begin(), perm.end(), 0);
      for (int i = 0; i < M; ++i) {
        const int j = i + static_cast<int>(member_rng.UniformInt(N - i));
        std::swap(perm[i], perm[j]);
        members.push_back(perm[i]);
      }
    }
    return members;
  }
  core::RngStream member_rng;
  double alpha_m = 0, alpha_v = 0;
  int64_t alpha_step = 0;
  double actor_loss = 0, alpha_loss = 0, log_pi_mean = 0;  // the agent's, last actor step
};

// y_b = r_b + γ(1 − terminated_b)(min_{k∈members} Q̄_k(s'_b, a'_b) − α log π(a'_b|s'_b)), with
// a' from the target noise of update t. done_on_truncated: the wrong reading, for contrast.
Vec RefTarget(const Model& md, const Snapshot& s, const SampledBatch& batch,
              const std::vector<int>& members, int64_t t, uint64_t seed,
              bool done_on_truncated = false) {
  const int B = static_cast<int>(batch.batch_size), A = md.A;
  std::vector<float> eps(static_cast<size_t>(B) * A);
  kernels::FillStandardNormal({seed, StreamPurpose::kTargetNoise, 0}, static_cast<uint64_t>(t), B,
                              A, eps);
  Vec next_a;
  const Vec log_pi = md.Sample(s.actor, batch.next_obs.data(), B, eps.data(), next_a);
  const Vec q_next = md.CriticQ(s.target, batch.next_obs.data(), next_a, B);
  const double alpha = std::exp(double{s.log_alpha});
  Vec y(B);
  for (int b = 0; b < B; ++b) {
    double q_min = INFINITY;
    for (int k : members) q_min = std::min(q_min, q_next[static_cast<size_t>(k) * B + b]);
    const bool done = batch.terminated[b] != 0 || (done_on_truncated && batch.truncated[b] != 0);
    y[b] = double{batch.reward[b]} + md.c.gamma * (done ? 0.0 : 1.0) * (q_min - alpha * log_pi[b]);
  }
  return y;
}

double Mean(const Vec& v) { return std::accumulate(v.begin(), v.end(), 0.0) / double(v.size()); }

struct RefCritic {
  Vec q, grad;
  double loss = 0;
};

// L_Q = Σ_k (1/B) Σ_b (Q_k − y_b)² at the pre-update parameters, and its parameter gradient.
RefCritic RefCriticLoss(const Model& md, const Snapshot& s, const SampledBatch& batch,
                        const Vec& y) {
  const int B = static_cast<int>(batch.batch_size), N = md.N;
  RefCritic r;
  const Vec a = ToDouble(batch.action);
  r.q = md.CriticQ(s.critic, batch.obs.data(), a, B);
  Vec dq(r.q.size());
  for (int k = 0; k < N; ++k) {
    for (int b = 0; b < B; ++b) {
      const double d = r.q[static_cast<size_t>(k) * B + b] - y[b];
      r.loss += d * d / B;
      dq[static_cast<size_t>(k) * B + b] = 2 * d / B;
    }
  }
  const Vec x = ConcatInput(batch.obs.data(), a, B, 1, md.S, md.A);
  r.grad.resize(s.critic.size());
  kernels::ref::EnsembleBackward<double>(md.critic_shape, s.critic.data(), x.data(),
                                         InputMode::kShared, B, dq.data(), r.grad.data(), {},
                                         nullptr);
  return r;
}

// L_π = mean_b[α log π(ã_b|s_b) − R_k Q_k(s_b, ã_b)], R = min or mean; log π [B] into log_pi.
double RefActorLoss(const Model& md, const Vec& actor, const Vec& critic,
                    const SampledBatch& batch, const std::vector<float>& eps, double alpha,
                    Vec* log_pi_out = nullptr) {
  const int B = static_cast<int>(batch.batch_size), N = md.N;
  Vec a;
  const Vec log_pi = md.Sample(actor, batch.obs.data(), B, eps.data(), a);
  const Vec q = md.CriticQ(critic, batch.obs.data(), a, B);
  double loss = 0;
  for (int b = 0; b < B; ++b) {
    double r = md.c.actor_reduce == CriticReduce::kMin ? INFINITY : 0.0;
    for (int k = 0; k < N; ++k) {
      const double qk = q[static_cast<size_t>(k) * B + b];
      r = md.c.actor_reduce == CriticReduce::kMin ? std::min(r, qk) : r + qk / N;
    }
    loss += alpha * log_pi[b] - r;
  }
  if (log_pi_out != nullptr) *log_pi_out = log_pi;
  return loss / B;
}

struct CheckedInfo {
  double target_gap = 0;  // |mean y over the members − mean y over all critics|
  std::vector<int> members;
};

// Runs agent.Update on `batch` and checks every piece of it against the reference.
CheckedInfo CheckedUpdate(Sac& agent, core::ThreadPool& pool, const SampledBatch& batch,
                          CrossUpdateModel& model, uint64_t seed) {
  const SacConfig& c = agent.config();
  const Model md(c);
  const int B = static_cast<int>(batch.batch_size), N = md.N, A = md.A;
  const Snapshot s = Take(agent);
  const int64_t t = agent.num_updates();
  SCOPED_TRACE("update " + std::to_string(t));
  CheckedInfo info;
  info.members = model.NextMembers(c);
  std::vector<int> all(N);
  std::iota(all.begin(), all.end(), 0);

  const Vec y = RefTarget(md, s, batch, info.members, t, seed);
  info.target_gap = std::abs(Mean(y) - Mean(RefTarget(md, s, batch, all, t, seed)));
  const RefCritic rc = RefCriticLoss(md, s, batch, y);
  Vec critic_after = s.critic, cm = s.critic_m, cv = s.critic_v;
  AdamDouble({.lr = c.critic_lr}, s.critic_step + 1, critic_after, cm, cv, rc.grad);

  const std::span<const Metric> metrics = agent.Update(pool, batch);
  const SacUpdateMetrics m = agent.last_metrics();
  EXPECT_EQ(agent.num_updates(), t + 1);

  // (0) the members the target used: the model's draw, distinct unless drawn with replacement.
  const std::span<const int> got = agent.last_target_members();
  EXPECT_EQ(std::vector<int>(got.begin(), got.end()), info.members);
  if (c.subset_draw == SubsetDraw::kDistinct || c.target_subset == 0) {
    EXPECT_EQ(std::set<int>(got.begin(), got.end()).size(), got.size());
  }

  // (1) target and critic loss.
  const double y_mean = Mean(y), q_mean = Mean(rc.q);
  EXPECT_NEAR(m.target_mean, y_mean, 1e-5 * std::max(1.0, std::abs(y_mean)));
  EXPECT_NEAR(m.q_mean, q_mean, 1e-5 * std::max(1.0, std::abs(q_mean)));
  EXPECT_NEAR(m.critic_loss, rc.loss, 2e-5 * std::max(1.0, std::abs(rc.loss)));

  // (2) critic gradient and Adam step.
  ExpectClose(agent.critics().grads(), rc.grad, 2e-5 * MaxAbs(rc.grad), 1e-4, "critic grad");
  EXPECT_EQ(agent.critics().adam_state().step, s.critic_step + 1);
  ExpectClose(agent.critics().params(), critic_after, 1e-7, 1e-5, "critic params after Adam");

  // (3) actor and α, every policy_delay-th update.
  const Vec critic_post = ToDouble(agent.critics().params());
  const bool actor_step = t % c.policy_delay == 0;
  EXPECT_EQ(m.actor_updated, actor_step);
  const double alpha = std::exp(double{s.log_alpha});
  if (actor_step) {
    std::vector<float> eps(static_cast<size_t>(B) * A);
    kernels::FillStandardNormal({seed, StreamPurpose::kActorNoise, 0}, static_cast<uint64_t>(t),
                                B, A, eps);
    Vec log_pi;
    const double loss = RefActorLoss(md, s.actor, critic_post, batch, eps, alpha, &log_pi);
    EXPECT_NEAR(m.actor_loss, loss, 2e-5 * std::max(1.0, std::abs(loss)));
    const double lp_mean = Mean(log_pi);
    EXPECT_NEAR(m.log_pi_mean, lp_mean, 1e-5 * std::max(1.0, std::abs(lp_mean)));

    const Vec g_fd = CentralDifferences(
        [&](const Vec& theta) { return RefActorLoss(md, theta, critic_post, batch, eps, alpha); },
        s.actor, 1e-6);
    EXPECT_GT(MaxAbs(g_fd), 1e-3);
    // The agent's gradient, recovered from its first moment: m_t = β1 m_{t−1} + (1 − β1) g.
    const std::span<const float> m_new = agent.actor().adam_state().m;
    Vec g_agent(g_fd.size());
    for (size_t i = 0; i < g_agent.size(); ++i) {
      g_agent[i] = (double{m_new[i]} - double{0.9f} * s.actor_m[i]) / double{0.1f};
    }
    ExpectClose(g_agent, g_fd, 1e-4 * MaxAbs(g_fd), 1e-3, "actor grad vs finite differences");
    EXPECT_EQ(agent.actor().adam_state().step, s.actor_step + 1);
    Vec actor_after = s.actor, am = s.actor_m, av = s.actor_v;
    AdamDouble({.lr = c.actor_lr}, s.actor_step + 1, actor_after, am, av, g_fd);
    ExpectClose(agent.actor().params(), actor_after, 1e-7, 1e-5, "actor params after Adam");

    // α: L_α = −mean[α (log π + H̄)], whose gradient wrt log α is L_α itself; Adam at alpha_lr.
    if (c.learn_alpha) {
      const double h_bar = c.target_entropy.value_or(-static_cast<double>(A));
      double a_loss = 0;
      for (double lp : log_pi) a_loss += -alpha * (lp + h_bar);
      a_loss /= B;
      EXPECT_NEAR(m.alpha_loss, a_loss, 1e-5 * std::max(1.0, std::abs(a_loss)));
      Vec p{double{s.log_alpha}}, mm{model.alpha_m}, vv{model.alpha_v};
      AdamDouble({.lr = c.alpha_lr}, ++model.alpha_step, p, mm, vv, {a_loss});
      model.alpha_m = mm[0];
      model.alpha_v = vv[0];
      EXPECT_NEAR(agent.temperature().log_alpha()[0], p[0], 1e-7);
      EXPECT_NE(agent.temperature().log_alpha()[0], s.log_alpha);
    } else {
      EXPECT_EQ(m.alpha_loss, 0.0);
      EXPECT_EQ(agent.temperature().log_alpha()[0], s.log_alpha);
    }
    model.actor_loss = m.actor_loss;
    model.alpha_loss = m.alpha_loss;
    model.log_pi_mean = m.log_pi_mean;
  } else {
    // Nothing of the actor or α moves; their metrics are the last step's.
    EXPECT_TRUE(SameBytes(agent.actor().params(), s.actor_f));
    EXPECT_EQ(agent.actor().adam_state().step, s.actor_step);
    EXPECT_EQ(agent.temperature().log_alpha()[0], s.log_alpha);
    EXPECT_EQ(m.actor_loss, model.actor_loss);
    EXPECT_EQ(m.alpha_loss, model.alpha_loss);
    EXPECT_EQ(m.log_pi_mean, model.log_pi_mean);
  }
  EXPECT_EQ(m.alpha, std::exp(double{agent.temperature().log_alpha()[0]}));
  EXPECT_EQ(m.alpha, agent.alpha());

  // (4) Polyak: target ← (1 − τ) target + τ online_after.
  Vec target_after(s.target.size());
  for (size_t i = 0; i < target_after.size(); ++i) {
    target_after[i] = (1 - c.tau) * s.target[i] + c.tau * critic_post[i];
  }
  ExpectClose(agent.critics().target_params(), target_after, 1e-7, 1e-6, "target after Polyak");

  // (5) the reported metrics: names in order, the typed values.
  const std::vector<std::string> names = {"critic_loss", "actor_loss",  "alpha_loss", "alpha",
                                          "qf_mean",     "target_mean", "log_pi_mean"};
  EXPECT_EQ(agent.MetricNames(), names);
  const std::vector<double> values = {m.critic_loss, m.actor_loss,  m.alpha_loss, m.alpha,
                                      m.q_mean,      m.target_mean, m.log_pi_mean};
  EXPECT_EQ(metrics.size(), names.size());
  for (size_t i = 0; i < std::min(metrics.size(), names.size()); ++i) {
    EXPECT_EQ(std::string(metrics[i].name), names[i]);
    EXPECT_EQ(metrics[i].value, values[i]) << names[i];
  }
  return info;
}

void ActAll(Sac& agent, core::ThreadPool& pool, int num_envs, uint64_t salt) {
  const std::vector<float> obs = RandomObs(num_envs, salt);
  std::vector<float> actions(static_cast<size_t>(num_envs) * kAct);
  std::vector<uint8_t> starts(num_envs, 0);
  agent.Act(pool, {obs.data(), num_envs, kObs}, starts, {actions.data(), num_envs, kAct});
}

// `updates` checked updates with acting in between.
std::vector<CheckedInfo> RunCheckedUpdates(const SacCase& config, uint64_t seed, int updates) {
  core::ThreadPool pool(1);
  Sac agent(config, Dims(config, 2, 3, seed));
  CrossUpdateModel model(seed);
  std::vector<CheckedInfo> infos;
  for (int u = 0; u < updates; ++u) {
    ActAll(agent, pool, 2, 100 + u);
    infos.push_back(CheckedUpdate(agent, pool, MakeBatch(config.batch_size, 500 + u), model, seed));
    if (::testing::Test::HasFailure()) break;
  }
  return infos;
}

// ---------------------------------------------------------------------------------------------
// 1: SAC's update.

TEST(SacUpdate, MatchesReference) { RunCheckedUpdates(SmallSac(6), kSeed, 3); }

TEST(SacUpdate, ThreeCriticsOtherNetworksAndTargetEntropy) {
  SacCase c = SmallSac(5);
  c.num_critics = 3;
  c.actor_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kCrelu,
                     .layer_norm = true};
  c.critic_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kRelu,
                      .layer_norm = false};
  c.target_entropy = -0.5;
  c.target_init = TargetInit::kIndependent;
  RunCheckedUpdates(c, kSeed + 1, 3);
}

TEST(SacUpdate, FixedAlphaMatchesReference) {
  SacCase c = SmallSac(6);
  c.learn_alpha = false;
  RunCheckedUpdates(c, kSeed + 2, 2);
}

TEST(SacUpdate, TruncatedRowsBootstrapTerminatedRowsDoNot) {
  const SacCase c = SmallSac(6);
  const Model md(c);
  core::ThreadPool pool(1);
  const SampledBatch batch = MakeBatch(c.batch_size, 700);
  Sac agent(c, Dims(c, 1, 1, kSeed));
  const Snapshot s = Take(agent);
  agent.Update(pool, batch);
  const SacUpdateMetrics m = agent.last_metrics();
  const Vec y = RefTarget(md, s, batch, {0, 1}, 0, kSeed);
  EXPECT_EQ(y[1], double{batch.reward[1]});  // terminated: exactly r
  EXPECT_NE(y[2], double{batch.reward[2]});  // truncated: bootstraps
  const Vec wrong = RefTarget(md, s, batch, {0, 1}, 0, kSeed, /*done_on_truncated=*/true);
  EXPECT_NEAR(m.target_mean, Mean(y), 1e-5);
  EXPECT_GT(std::abs(m.target_mean - Mean(wrong)), 1e-3);
  // Flipping truncated changes nothing; flipping terminated changes the target.
  SampledBatch flipped_trunc = batch, flipped_term = batch;
  for (auto& v : flipped_trunc.truncated) v = v ? 0 : 1;
  flipped_term.terminated[0] = 1;
  Sac a1(c, Dims(c, 1, 1, kSeed)), a2(c, Dims(c, 1, 1, kSeed)), a3(c, Dims(c, 1, 1, kSeed));
  a1.Update(pool, batch);
  a2.Update(pool, flipped_trunc);
  a3.Update(pool, flipped_term);
  EXPECT_EQ(a1.last_metrics().critic_loss, m.critic_loss);
  EXPECT_EQ(a1.last_metrics().target_mean, a2.last_metrics().target_mean);
  EXPECT_TRUE(SameBytes(a1.critics().params(), a2.critics().params()));
  EXPECT_TRUE(SameBytes(a1.actor().params(), a2.actor().params()));
  EXPECT_NE(a1.last_metrics().target_mean, a3.last_metrics().target_mean);
}

TEST(SacUpdate, TargetCriticsStartAsCopiesByDefault) {
  SacCase c = SmallSac();
  Sac copy(c, Dims(c, 1, 1, kSeed));
  EXPECT_TRUE(SameBytes(copy.critics().params(), copy.critics().target_params()));
  EXPECT_EQ(copy.alpha(), std::exp(double{static_cast<float>(std::log(c.init_alpha))}));
  c.target_init = TargetInit::kIndependent;
  Sac independent(c, Dims(c, 1, 1, kSeed));
  EXPECT_TRUE(SameBytes(copy.critics().params(), independent.critics().params()));
  EXPECT_FALSE(SameBytes(independent.critics().params(), independent.critics().target_params()));
}

// ---------------------------------------------------------------------------------------------
// 2: REDQ.

TEST(RedqUpdate, MatchesReferenceWithDrawnDistinctMembers) {
  const std::vector<CheckedInfo> infos = RunCheckedUpdates(SmallRedq(5, 2, 7), kSeed, 6);
  ASSERT_EQ(infos.size(), 6u);
  // The test can tell "min over the drawn members" from "min over all critics", and the draws
  // vary between updates.
  double max_gap = 0;
  std::set<std::vector<int>> distinct_draws;
  for (const CheckedInfo& i : infos) {
    max_gap = std::max(max_gap, i.target_gap);
    ASSERT_EQ(i.members.size(), 2u);
    distinct_draws.insert(i.members);
  }
  EXPECT_GT(max_gap, 1e-3);
  EXPECT_GT(distinct_draws.size(), 1u);
}

TEST(RedqUpdate, WithReplacementDrawsAndMinActor) {
  SacCase c = SmallRedq(3, 3, 6);
  c.subset_draw = SubsetDraw::kWithReplacement;
  c.actor_reduce = CriticReduce::kMin;
  const std::vector<CheckedInfo> infos = RunCheckedUpdates(c, kSeed + 3, 6);
  ASSERT_EQ(infos.size(), 6u);
  int repeats = 0;
  for (const CheckedInfo& i : infos) {
    repeats += std::set<int>(i.members.begin(), i.members.end()).size() < i.members.size();
  }
  EXPECT_GT(repeats, 0);  // with replacement really repeats members
}

TEST(RedqUpdate, MeanActorReduceDiffersFromMin) {
  // The same agent state with actor_reduce min vs mean: the critic step is identical, the actor
  // step is not (and each matched its own reference in the checked runs).
  SacCase mean = SmallRedq(5, 2, 7), min = mean;
  min.actor_reduce = CriticReduce::kMin;
  core::ThreadPool pool(1);
  Sac a(mean, Dims(mean, 1, 1, kSeed)), b(min, Dims(min, 1, 1, kSeed));
  const SampledBatch batch = MakeBatch(7, 31);
  a.Update(pool, batch);
  b.Update(pool, batch);
  EXPECT_TRUE(SameBytes(a.critics().params(), b.critics().params()));
  EXPECT_NE(a.last_metrics().actor_loss, b.last_metrics().actor_loss);
  EXPECT_FALSE(SameBytes(a.actor().params(), b.actor().params()));
}

TEST(RedqUpdate, PolicyDelayStepsActorAndAlphaOnlyEveryThirdUpdate) {
  const SacCase c = SmallRedq(5, 2, 6, /*policy_delay=*/3);
  core::ThreadPool pool(1);
  Sac agent(c, Dims(c, 1, 1, kSeed + 4));
  CrossUpdateModel model(kSeed + 4);
  std::vector<int> flags;
  for (int u = 0; u < 7; ++u) {
    const std::vector<float> critic_before = Copy(agent.critics().params());
    const std::vector<float> actor_before = Copy(agent.actor().params());
    const float log_alpha_before = agent.temperature().log_alpha()[0];
    CheckedUpdate(agent, pool, MakeBatch(c.batch_size, 600 + u), model, kSeed + 4);
    if (HasFailure()) return;
    flags.push_back(agent.last_metrics().actor_updated ? 1 : 0);
    EXPECT_FALSE(SameBytes(agent.critics().params(), critic_before)) << u;
    EXPECT_EQ(!SameBytes(agent.actor().params(), actor_before), u % 3 == 0) << u;
    EXPECT_EQ(agent.temperature().log_alpha()[0] != log_alpha_before, u % 3 == 0) << u;
  }
  EXPECT_EQ(flags, (std::vector<int>{1, 0, 0, 1, 0, 0, 1}));
  EXPECT_EQ(agent.actor().adam_state().step, 3);
  EXPECT_EQ(agent.critics().adam_state().step, 7);
}

TEST(RedqDefaults, ConfigAndTrainingDefaults) {
  const RedqConfig r;
  EXPECT_STREQ(r.algorithm, "redq");
  EXPECT_EQ(r.num_critics, 10);
  EXPECT_EQ(r.target_subset, 2);
  EXPECT_EQ(r.subset_draw, SubsetDraw::kDistinct);
  EXPECT_EQ(r.actor_reduce, CriticReduce::kMean);
  EXPECT_EQ(r.policy_delay, 20);
  EXPECT_EQ(MakeAgentConfig("redq")->training_defaults().updates_per_step, 20.0);
  EXPECT_EQ(MakeAgentConfig("sac")->training_defaults().updates_per_step, 1.0);
  const SacConfig sac;
  EXPECT_EQ(sac.num_critics, 2);
  EXPECT_EQ(sac.target_subset, 0);
  EXPECT_EQ(sac.actor_reduce, CriticReduce::kMin);
  EXPECT_EQ(sac.policy_delay, 1);
  EXPECT_EQ(sac.gamma, 0.99);
  EXPECT_EQ(sac.tau, 0.005);
  EXPECT_EQ(sac.init_alpha, 1.0);
  // The registry's REDQ builds the SAC engine with REDQ's switches.
  std::unique_ptr<Agent> agent = MakeAgentConfig("redq")->Make(Dims(SacCase{}, 1, 1, kSeed));
  auto* sac_agent = dynamic_cast<Sac*>(agent.get());
  ASSERT_NE(sac_agent, nullptr);
  EXPECT_EQ(sac_agent->config().num_critics, 10);
  EXPECT_EQ(sac_agent->config().target_subset, 2);
  EXPECT_EQ(sac_agent->last_target_members().size(), 2u);
  EXPECT_EQ(sac_agent->Export().algorithm, "redq");
}

// ---------------------------------------------------------------------------------------------
// 3: acting and evaluation.

TEST(SacEval, MeanActionIsTanhOfMu) {
  const SacCase c = SmallSac();
  const Model md(c);
  core::ThreadPool pool(1);
  Sac agent(c, Dims(c, 1, 4, kSeed));
  for (int call = 0; call < 2; ++call) {
    if (call == 1) agent.Update(pool, MakeBatch(c.batch_size, 3));  // other parameters
    const std::vector<float> obs = RandomObs(3, 40 + call);
    std::vector<float> actions(3 * kAct), again(3 * kAct);
    agent.ActEval(pool, {obs.data(), 3, kObs}, {actions.data(), 3, kAct});
    agent.ActEval(pool, {obs.data(), 3, kObs}, {again.data(), 3, kAct});
    EXPECT_TRUE(SameBytes(actions, again));  // deterministic
    const Vec out = md.ActorOut(ToDouble(agent.actor().params()), obs.data(), 3);
    Vec expected(3 * kAct);
    for (int r = 0; r < 3; ++r) {
      for (int j = 0; j < kAct; ++j) expected[r * kAct + j] = std::tanh(out[r * 2 * kAct + j]);
    }
    ExpectClose(actions, expected, 1e-6, 0, "tanh(mu), call " + std::to_string(call));
  }
}

// The mean of 100 samples of tanh(u) per row from `streams` (one per row).
Vec RefSampleMean(const Model& md, const Vec& actor, const std::vector<float>& obs, int rows,
                  std::vector<core::RngStream>& streams) {
  const Vec out = md.ActorOut(actor, obs.data(), rows);
  Vec mean(static_cast<size_t>(rows) * kAct, 0.0);
  for (int s = 0; s < 100; ++s) {
    for (int r = 0; r < rows; ++r) {
      float eps[kAct];
      for (float& e : eps) e = static_cast<float>(streams[r].Normal());
      double a[kAct];
      SquashedSample(&out[static_cast<size_t>(r) * 2 * kAct], kAct, eps, a);
      for (int j = 0; j < kAct; ++j) mean[r * kAct + j] += a[j] / 100;
    }
  }
  return mean;
}

TEST(SacEval, SampleMeanUsesEvaluationKeyedStreams) {
  SacCase c = SmallSac();
  c.eval_action = SacEvalAction::kSampleMean;
  const Model md(c);
  constexpr int kRows = 3;
  core::ThreadPool pool(1);
  Sac agent(c, Dims(c, 1, 4, kSeed));
  const Vec actor = ToDouble(agent.actor().params());
  const auto streams_of = [&](uint64_t evaluation) {
    std::vector<core::RngStream> s;
    for (uint64_t r = 0; r < kRows; ++r) {
      s.emplace_back(kSeed, StreamPurpose::kEvalNoise, (evaluation << 32) | r);
    }
    return s;
  };
  const std::vector<float> obs = RandomObs(kRows, 41), obs2 = RandomObs(kRows, 42);
  std::vector<float> act(kRows * kAct);
  // Before any BeginEvaluation: evaluation 0.
  std::vector<core::RngStream> s0 = streams_of(0);
  agent.ActEval(pool, {obs.data(), kRows, kObs}, {act.data(), kRows, kAct});
  ExpectClose(act, RefSampleMean(md, actor, obs, kRows, s0), 2e-6, 0, "evaluation 0");
  // Evaluation 5, two calls: the second continues the streams.
  agent.BeginEvaluation(5);
  std::vector<core::RngStream> s5 = streams_of(5);
  std::vector<float> first(kRows * kAct), second(kRows * kAct);
  agent.ActEval(pool, {obs.data(), kRows, kObs}, {first.data(), kRows, kAct});
  ExpectClose(first, RefSampleMean(md, actor, obs, kRows, s5), 2e-6, 0, "evaluation 5 call 0");
  agent.ActEval(pool, {obs2.data(), kRows, kObs}, {second.data(), kRows, kAct});
  ExpectClose(second, RefSampleMean(md, actor, obs2, kRows, s5), 2e-6, 0, "evaluation 5 call 1");
  // Fewer rows use the first rows' streams.
  agent.BeginEvaluation(5);
  std::vector<float> two(2 * kAct);
  agent.ActEval(pool, {obs.data(), 2, kObs}, {two.data(), 2, kAct});
  EXPECT_TRUE(SameBytes(two, std::span<const float>(first).first(2 * kAct)));
  // Rerunning evaluation 5 repeats it exactly; evaluation 6 differs.
  agent.BeginEvaluation(5);
  agent.ActEval(pool, {obs.data(), kRows, kObs}, {act.data(), kRows, kAct});
  EXPECT_TRUE(SameBytes(act, first));
  agent.BeginEvaluation(6);
  agent.ActEval(pool, {obs.data(), kRows, kObs}, {act.data(), kRows, kAct});
  EXPECT_FALSE(SameBytes(act, first));
  // The sample mean is not tanh(μ) (it is a different action, not a relabelled one).
  const Vec out = md.ActorOut(actor, obs.data(), kRows);
  EXPECT_GT(std::abs(first[0] - std::tanh(out[0])), 1e-4);
}

TEST(SacAct, EachEnvUsesItsOwnPolicyNoiseStream) {
  SacCase c = SmallSac();
  c.eval_action = SacEvalAction::kSampleMean;
  const Model md(c);
  constexpr int kEnvs = 3;
  core::ThreadPool pool(1);
  Sac agent(c, Dims(c, kEnvs, 2, kSeed));
  std::vector<core::RngStream> noise;
  for (int i = 0; i < kEnvs; ++i) noise.emplace_back(kSeed, StreamPurpose::kPolicyNoise, i);
  for (int st = 0; st < 6; ++st) {
    // Updates and evaluations in between touch neither the env streams nor acting.
    if (st == 2) agent.Update(pool, MakeBatch(c.batch_size, 8));
    if (st == 3) {
      const std::vector<float> e = RandomObs(2, 9);
      std::vector<float> ea(2 * kAct);
      agent.ActEval(pool, {e.data(), 2, kObs}, {ea.data(), 2, kAct});
    }
    const std::vector<float> obs = RandomObs(kEnvs, 900 + st);
    std::vector<uint8_t> starts(kEnvs, st == 0 ? 1 : 0);
    std::vector<float> actions(kEnvs * kAct);
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    const Vec out = md.ActorOut(ToDouble(agent.actor().params()), obs.data(), kEnvs);
    for (int i = 0; i < kEnvs; ++i) {
      float eps[kAct];
      for (float& e : eps) e = static_cast<float>(noise[i].Normal());
      double a[kAct];
      SquashedSample(&out[static_cast<size_t>(i) * 2 * kAct], kAct, eps, a);
      for (int j = 0; j < kAct; ++j) {
        EXPECT_NEAR(actions[i * kAct + j], a[j], 1e-5) << "env " << i << " step " << st;
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------
// 4: determinism.

struct AgentRun {
  std::vector<float> critic, target, actor, actions;
  float log_alpha = 0;
  std::vector<double> metrics;
  std::vector<int> members;
};

AgentRun RunAgent(const SacCase& c, int threads, uint64_t seed) {
  core::ThreadPool pool(threads);
  constexpr int kEnvs = 3;
  Sac agent(c, Dims(c, kEnvs, 4, seed));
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
    const std::span<const int> members = agent.last_target_members();
    run.members.insert(run.members.end(), members.begin(), members.end());
  }
  agent.BeginEvaluation(2);
  const std::vector<float> obs = RandomObs(4, 99);
  std::vector<float> eval(4 * kAct);
  agent.ActEval(pool, {obs.data(), 4, kObs}, {eval.data(), 4, kAct});
  run.actions.insert(run.actions.end(), eval.begin(), eval.end());
  run.critic = Copy(agent.critics().params());
  run.target = Copy(agent.critics().target_params());
  run.actor = Copy(agent.actor().params());
  run.log_alpha = agent.temperature().log_alpha()[0];
  return run;
}

void CheckThreadCounts(SacCase c) {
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
    EXPECT_TRUE(SameBytes(one.actions, other.actions));
    EXPECT_EQ(std::memcmp(&one.log_alpha, &other.log_alpha, sizeof(float)), 0);
    ASSERT_EQ(one.metrics.size(), other.metrics.size());
    EXPECT_EQ(std::memcmp(one.metrics.data(), other.metrics.data(),
                          one.metrics.size() * sizeof(double)),
              0);
    EXPECT_EQ(one.members, other.members);
  }
  const AgentRun seed2 = RunAgent(c, 1, kSeed + 1);
  EXPECT_FALSE(SameBytes(one.critic, seed2.critic));
  EXPECT_FALSE(SameBytes(one.actor, seed2.actor));
  EXPECT_FALSE(SameBytes(one.actions, seed2.actions));
}

TEST(SacDeterminism, ThreadCountDoesNotChangeAnythingSac) {
  SacCase c = SmallSac();
  c.eval_action = SacEvalAction::kSampleMean;
  CheckThreadCounts(c);
}

TEST(SacDeterminism, ThreadCountDoesNotChangeAnythingRedq) {
  SacCase c = SmallRedq(5, 2, 7, /*policy_delay=*/2);
  c.eval_action = SacEvalAction::kSampleMean;
  CheckThreadCounts(c);
}

// ---------------------------------------------------------------------------------------------
// 5: checkpoints.

TEST(SacCheckpoint, LoadedAgentContinuesExactly) {
  SacCase c = SmallRedq(5, 2, 7, /*policy_delay=*/3);
  c.eval_action = SacEvalAction::kSampleMean;
  core::ThreadPool pool(2);
  constexpr int kEnvs = 3;
  const auto path = std::filesystem::temp_directory_path() /
                    fmt::format("sac_agent_{}.pbac", ::getpid());
  const auto step = [&](Sac& agent, int u, std::vector<float>& trace) {
    const std::vector<float> obs = RandomObs(kEnvs, 40 + u);
    std::vector<float> actions(kEnvs * kAct), eval(4 * kAct);
    const std::vector<uint8_t> starts = {uint8_t(u % 4 == 0), 0, uint8_t(u % 3 == 0)};
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    for (const Metric& m : agent.Update(pool, MakeBatch(c.batch_size, 60 + u))) {
      trace.push_back(static_cast<float>(m.value));
    }
    for (int k : agent.last_target_members()) trace.push_back(static_cast<float>(k));
    if (u == 5 || u == 10) agent.BeginEvaluation(u);  // saved mid-evaluation 5
    const std::vector<float> eval_obs = RandomObs(4, 90 + u);
    agent.ActEval(pool, {eval_obs.data(), 4, kObs}, {eval.data(), 4, kAct});
    trace.insert(trace.end(), actions.begin(), actions.end());
    trace.insert(trace.end(), eval.begin(), eval.end());
  };
  Sac saved(c, Dims(c, kEnvs, 4, kSeed));
  std::vector<float> ignored;
  for (int u = 0; u < 7; ++u) step(saved, u, ignored);  // next update (7) is no actor step
  {
    core::CheckpointWriter w;
    saved.SaveState(w, "agent");
    w.Commit(path);
  }
  Sac loaded(c, Dims(c, kEnvs, 4, kSeed));
  loaded.LoadState(core::CheckpointReader::Open(path), "agent");
  EXPECT_EQ(loaded.num_updates(), 7);
  EXPECT_TRUE(SameBytes(saved.critics().params(), loaded.critics().params()));
  std::vector<float> trace_saved, trace_loaded;
  for (int u = 7; u < 12; ++u) {
    step(saved, u, trace_saved);
    step(loaded, u, trace_loaded);
    EXPECT_EQ(saved.last_metrics().actor_loss, loaded.last_metrics().actor_loss) << u;
    EXPECT_EQ(saved.last_metrics().log_pi_mean, loaded.last_metrics().log_pi_mean) << u;
    EXPECT_EQ(saved.last_metrics().alpha_loss, loaded.last_metrics().alpha_loss) << u;
  }
  EXPECT_TRUE(SameBytes(trace_saved, trace_loaded));
  EXPECT_TRUE(SameBytes(saved.critics().params(), loaded.critics().params()));
  EXPECT_TRUE(SameBytes(saved.critics().target_params(), loaded.critics().target_params()));
  EXPECT_TRUE(SameBytes(saved.actor().params(), loaded.actor().params()));
  EXPECT_EQ(saved.temperature().log_alpha()[0], loaded.temperature().log_alpha()[0]);
  // Without the load, a fresh agent would have continued differently.
  Sac fresh(c, Dims(c, kEnvs, 4, kSeed));
  std::vector<float> trace_fresh;
  for (int u = 7; u < 12; ++u) step(fresh, u, trace_fresh);
  EXPECT_FALSE(SameBytes(trace_saved, trace_fresh));
  std::filesystem::remove(path);
}

// ---------------------------------------------------------------------------------------------
// 6: divergence.

TEST(SacDivergence, NonFiniteRewardThrowsNumerical) {
  const SacCase c = SmallRedq(5, 2, 6);
  ExpectNonFiniteRewardDiverges([&] { return Sac(c, Dims(c, 1, 1, kSeed)); },
                                [&](uint64_t salt) { return MakeBatch(c.batch_size, salt); },
                                "critic loss");
}

// ---------------------------------------------------------------------------------------------
// 7: config validation.

struct BadCase {
  const char* key;
  std::function<void(SacCase&)> set;
};

std::vector<BadCase> BadCases() {
  return {
      {"model.num_critics", [](SacCase& c) { c.num_critics = 0; }},
      {"model.target_subset", [](SacCase& c) { c.target_subset = c.num_critics + 1; }},
      {"model.target_subset", [](SacCase& c) { c.target_subset = -1; }},
      {"model.policy_delay", [](SacCase& c) { c.policy_delay = 0; }},
      {"training.gamma", [](SacCase& c) { c.gamma = 1.0; }},
      {"training.gamma", [](SacCase& c) { c.gamma = -0.1; }},
      {"training.tau", [](SacCase& c) { c.tau = 0.0; }},
      {"training.tau", [](SacCase& c) { c.tau = 1.5; }},
      {"model.actor_lr", [](SacCase& c) { c.actor_lr = 0; }},
      {"model.critic_lr", [](SacCase& c) { c.critic_lr = std::nan(""); }},
      {"model.alpha_lr", [](SacCase& c) { c.alpha_lr = INFINITY; }},
      {"model.init_alpha", [](SacCase& c) { c.init_alpha = 0; }},
      {"model.target_entropy", [](SacCase& c) { c.target_entropy = std::nan(""); }},
  };
}

TEST(SacConfigValidation, BadValuesThrowUsageNamingTheKey) {
  for (const BadCase& bad : BadCases()) {
    for (SacCase c : {SmallSac(), SmallRedq()}) {
      bad.set(c);
      SCOPED_TRACE(bad.key);
      try {
        Sac agent(c, Dims(c, 1, 1, kSeed));
        ADD_FAILURE() << "no error";
      } catch (const core::Error& e) {
        EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
        EXPECT_TRUE(Contains(e.what(), std::string(bad.key) + " = ")) << e.what();
      }
      EXPECT_THROW(c.Validate(), core::Error);
    }
  }
  // The edges that are allowed.
  SacCase ok = SmallRedq(5, 5);
  ok.gamma = 0.0;
  ok.tau = 1.0;
  EXPECT_NO_THROW(Sac(ok, Dims(ok, 1, 1, kSeed)));
  ok.target_subset = 0;
  EXPECT_NO_THROW(Sac(ok, Dims(ok, 1, 1, kSeed)));
  // The dimensions the trainer hands over are checked too.
  for (const auto& [envs, batch, key] : {std::tuple{0, 6, "env.num_envs = 0"},
                                         std::tuple{1, 0, "training.batch_size = 0"}}) {
    SacCase c = SmallSac();
    c.batch_size = batch;
    try {
      Sac agent(c, Dims(c, envs, 1, kSeed));
      ADD_FAILURE() << "no error for " << key;
    } catch (const core::Error& e) {
      EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
      EXPECT_TRUE(Contains(e.what(), key)) << e.what();
    }
  }
}

// Every key a validation error names is a key the user can set (RegisterSettings), so the
// message points at the flag to change. Includes the network keys.
TEST(SacConfigValidation, ErrorsNameRegisteredKeys) {
  std::vector<BadCase> cases = BadCases();
  cases.push_back({"model.actor_hidden_dim", [](SacCase& c) { c.actor_network.hidden_dim = 0; }});
  cases.push_back({"model.critic_num_layers", [](SacCase& c) { c.critic_network.num_layers = 0; }});
  SacConfig registered;
  core::Settings settings;
  RegisterSettings(settings, registered);
  const std::vector<std::string> keys = settings.Keys();
  for (const BadCase& bad : cases) {
    SacCase c = SmallSac();
    bad.set(c);
    SCOPED_TRACE(bad.key);
    EXPECT_NE(std::find(keys.begin(), keys.end(), bad.key), keys.end()) << "not registered";
    try {
      c.Validate();
      ADD_FAILURE() << "no error";
    } catch (const core::Error& e) {
      EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
      const std::string what = e.what();
      const std::string named = what.substr(0, what.find(" = "));
      EXPECT_NE(std::find(keys.begin(), keys.end(), named), keys.end())
          << "the error names '" << named << "', which is not a key: " << what;
    }
  }
}

}  // namespace
}  // namespace pbac::agents
