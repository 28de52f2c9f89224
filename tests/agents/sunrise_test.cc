// agents/sunrise.h: SUNRISE (algorithms.md §8) with N = 3 members on tiny synthetic batches,
// checked against independent double-precision computations:
// - insertion masks replayed from (seed, kBootstrapMask, 1);
// - the weighted backup (a'_i from member i's own network, target critics 2i, 2i+1, σ_b over all
//   2N, w_b = sigmoid(−T σ_b) + 0.5), the masked weighted critic losses, their gradient through
//   kernels::ref::EnsembleBackward<double> and Adam; per-member actor losses through the updated
//   critics with gradients by central differences and Adam; the log α step; Polyak; metrics;
//   a member with all-zero masks learns nothing;
// - UCB acting over the 2N online critics, per-episode members with λ = 0, evaluation (mean of
//   tanh(μ_i)), thread-count determinism, checkpoints, divergence, mask-less batches.
#include "agents/sunrise.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <set>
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
constexpr int kN = 3;
constexpr uint64_t kSeed = 55555;

// A batch with N-wide masks: member 0 b % 2 == 0, member 1 none, member 2 b % 3 != 0.
SampledBatch MakeBatch(int B, uint64_t salt) {
  const SampledBatch base = test::MakeBatch(B, kObs, kAct, salt);
  SampledBatch batch(B, kObs, kAct, kN);
  batch.obs = base.obs;
  batch.action = base.action;
  batch.reward = base.reward;
  batch.next_obs = base.next_obs;
  batch.terminated = base.terminated;
  batch.truncated = base.truncated;
  batch.indices = base.indices;
  for (int b = 0; b < B; ++b) {
    batch.masks[b * kN + 0] = b % 2 == 0;
    batch.masks[b * kN + 1] = 0;
    batch.masks[b * kN + 2] = b % 3 != 0;
  }
  return batch;
}
std::vector<float> RandomObs(int rows, uint64_t salt) { return test::RandomObs(rows, kObs, salt); }

using SunriseCase = test::WithBatch<SunriseConfig, 8>;

SunriseCase SmallSunrise(int B = 8, double temperature = 0.5) {
  SunriseCase c;
  c.num_members = kN;
  c.batch_size = B;
  c.temperature = temperature;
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

AgentDims Dims(const SunriseCase& c, int envs, int eval_rows, uint64_t seed) {
  return test::DimsFor(c, kObs, kAct, envs, eval_rows, seed);
}

// ---------------------------------------------------------------------------------------------
// An independent double-precision model.

struct Model {
  SunriseConfig c;
  int S = kObs, A = kAct, N = kN;
  kernels::EnsembleMlpShape actor_shape, critic_shape;

  explicit Model(const SunriseConfig& config) : c(config), N(config.num_members) {
    actor_shape = config.actor_network.Shape(N, S, 2 * A);
    critic_shape = config.critic_network.Shape(2 * N, S + A, 1);
  }
  // [N x rows x 2A]: member i's μ then log σ.
  Vec ActorOut(const Vec& params, const float* obs, int rows) const {
    const Vec x(obs, obs + static_cast<size_t>(rows) * S);
    return test::RefForward(actor_shape, params, x, InputMode::kShared, rows);
  }
  // a [N x rows x A], log π [N x rows] for eps [N x rows x A].
  Vec Sample(const Vec& actor, const float* obs, int rows, const float* eps, Vec& a) const {
    const Vec out = ActorOut(actor, obs, rows);
    a.assign(static_cast<size_t>(N) * rows * A, 0.0);
    Vec log_pi(static_cast<size_t>(N) * rows);
    for (size_t r = 0; r < log_pi.size(); ++r) {
      log_pi[r] = SquashedSample(&out[r * 2 * A], A, &eps[r * A], &a[r * A]);
    }
    return log_pi;
  }
  // Q [2N x rows], critic k at (s_b, a_{k/2, b}) for member actions [N x rows x A].
  Vec CriticAtMemberActions(const Vec& params, const float* obs, const Vec& member_a,
                            int rows) const {
    Vec per_critic(static_cast<size_t>(2 * N) * rows * A);
    for (int k = 0; k < 2 * N; ++k) {
      std::copy_n(&member_a[static_cast<size_t>(k / 2) * rows * A], static_cast<size_t>(rows) * A,
                  &per_critic[static_cast<size_t>(k) * rows * A]);
    }
    const Vec x = ConcatInput(obs, per_critic, rows, 2 * N, S, A);
    return test::RefForward(critic_shape, params, x, InputMode::kPerMember, rows);
  }
};

struct Snapshot {
  Vec critic, target, actor, critic_m, critic_v, actor_m, actor_v;
  std::vector<float> critic_f, actor_f, log_alpha;
  int64_t critic_step = 0, actor_step = 0;
};

Snapshot Take(Sunrise& agent) {
  Snapshot s;
  s.critic = ToDouble(agent.critics().params());
  s.critic_f = Copy(agent.critics().params());
  s.target = ToDouble(agent.critics().target_params());
  s.actor = ToDouble(agent.actor().params());
  s.actor_f = Copy(agent.actor().params());
  s.critic_m = ToDouble(agent.critics().adam_state().m);
  s.critic_v = ToDouble(agent.critics().adam_state().v);
  s.critic_step = agent.critics().adam_state().step;
  s.actor_m = ToDouble(agent.actor().adam_state().m);
  s.actor_v = ToDouble(agent.actor().adam_state().v);
  s.actor_step = agent.actor().adam_state().step;
  s.log_alpha = Copy(agent.log_alpha());
  return s;
}

// log α's Adam, kept by the test across updates.
struct AlphaModel {
  Vec m = Vec(kN, 0.0), v = Vec(kN, 0.0);
  int64_t step = 0;
};

double Mask(const SampledBatch& batch, int b, int i) {
  return batch.masks[static_cast<size_t>(b) * kN + i] ? 1.0 : 0.0;
}

// Σ_i Σ_b m_bi (α_i log π_i − min_j Q_{2i+j}) / (Σ_b m_bi + 1) at `actor`, through `critic`.
double RefActorLoss(const Model& md, const Vec& actor, const Vec& critic,
                    const SampledBatch& batch, const std::vector<float>& eps, const Vec& alpha,
                    Vec* log_pi_out = nullptr) {
  const int B = static_cast<int>(batch.batch_size);
  Vec a;
  const Vec log_pi = md.Sample(actor, batch.obs.data(), B, eps.data(), a);
  const Vec q = md.CriticAtMemberActions(critic, batch.obs.data(), a, B);
  double loss = 0;
  for (int i = 0; i < md.N; ++i) {
    double count = 0, sum = 0;
    for (int b = 0; b < B; ++b) {
      count += Mask(batch, b, i);
      const double q_min = std::min(q[(2 * size_t(i)) * B + b], q[(2 * size_t(i) + 1) * B + b]);
      sum += Mask(batch, b, i) * (alpha[i] * log_pi[size_t(i) * B + b] - q_min);
    }
    loss += sum / (count + 1);
  }
  if (log_pi_out != nullptr) *log_pi_out = log_pi;
  return loss;
}

// Parameters of ensemble member `member` (all layers' weights and biases) are unchanged.
bool MemberUnchanged(const kernels::EnsembleMlpShape& shape, std::span<const float> before,
                     std::span<const float> after, int member) {
  for (int l = 0; l < shape.num_layers; ++l) {
    const int64_t w = shape.WeightOffset(l, member), b = shape.BiasOffset(l, member);
    const int64_t nw = int64_t{shape.LayerOutDim(l)} * shape.LayerInDim(l);
    if (!SameBytes(before.subspan(w, nw), after.subspan(w, nw))) return false;
    if (!SameBytes(before.subspan(b, shape.LayerOutDim(l)), after.subspan(b, shape.LayerOutDim(l))))
      return false;
  }
  return true;
}

struct CheckedInfo {
  double weight_mean = 0;
};

CheckedInfo CheckedUpdate(Sunrise& agent, core::ThreadPool& pool, const SampledBatch& batch,
                          AlphaModel& alpha_model, uint64_t seed) {
  const SunriseConfig& c = agent.config();
  const Model md(c);
  const int B = static_cast<int>(batch.batch_size), N = md.N, A = md.A;
  const Snapshot s = Take(agent);
  const int64_t t = agent.num_updates();
  SCOPED_TRACE("update " + std::to_string(t));
  CheckedInfo info;
  Vec alpha(N), denom(N, 1.0);
  for (int i = 0; i < N; ++i) {
    alpha[i] = std::exp(double{s.log_alpha[i]});
    for (int b = 0; b < B; ++b) denom[i] += Mask(batch, b, i);
  }

  // (1) weighted targets.
  std::vector<float> eps_t(static_cast<size_t>(N) * B * A);
  kernels::FillStandardNormal({seed, StreamPurpose::kTargetNoise, 0}, static_cast<uint64_t>(t),
                              int64_t{N} * B, A, eps_t);
  Vec a_next;
  const Vec lp_next = md.Sample(s.actor, batch.next_obs.data(), B, eps_t.data(), a_next);
  const Vec q_next = md.CriticAtMemberActions(s.target, batch.next_obs.data(), a_next, B);
  Vec w(B), y(static_cast<size_t>(N) * B);
  for (int b = 0; b < B; ++b) {
    double mean = 0;
    for (int k = 0; k < 2 * N; ++k) mean += q_next[size_t(k) * B + b] / (2 * N);
    double var = 0;
    for (int k = 0; k < 2 * N; ++k) {
      var += (q_next[size_t(k) * B + b] - mean) * (q_next[size_t(k) * B + b] - mean) / (2 * N);
    }
    w[b] = 1.0 / (1.0 + std::exp(c.temperature * std::sqrt(var))) + 0.5;
    const double nd = batch.terminated[b] ? 0.0 : 1.0;
    for (int i = 0; i < N; ++i) {
      const double q_min =
          std::min(q_next[(2 * size_t(i)) * B + b], q_next[(2 * size_t(i) + 1) * B + b]);
      y[size_t(i) * B + b] =
          double{batch.reward[b]} + c.gamma * nd * (q_min - alpha[i] * lp_next[size_t(i) * B + b]);
    }
  }
  info.weight_mean = test::MeanOf(w);

  // (2) critic loss, gradient, Adam.
  const Vec act = ToDouble(batch.action);
  const Vec x = ConcatInput(batch.obs.data(), act, B, 1, md.S, md.A);
  const Vec q = test::RefForward(md.critic_shape, s.critic, x, InputMode::kShared, B);
  double critic_loss = 0;
  Vec dq(q.size());
  for (int k = 0; k < 2 * N; ++k) {
    const int i = k / 2;
    for (int b = 0; b < B; ++b) {
      const double d = q[size_t(k) * B + b] - y[size_t(i) * B + b];
      const double mw = Mask(batch, b, i) * w[b];
      critic_loss += mw * d * d / denom[i];
      dq[size_t(k) * B + b] = 2 * mw * d / denom[i];
    }
  }
  const Vec critic_grad = test::RefParamGrad(md.critic_shape, s.critic, x, InputMode::kShared, B, dq);
  Vec critic_after = s.critic, cm = s.critic_m, cv = s.critic_v;
  AdamDouble({.lr = c.critic_lr}, s.critic_step + 1, critic_after, cm, cv, critic_grad);

  const std::span<const Metric> metrics = agent.Update(pool, batch);
  const SunriseUpdateMetrics m = agent.last_metrics();
  EXPECT_EQ(agent.num_updates(), t + 1);

  const double y_mean = test::MeanOf(y), q_mean = test::MeanOf(q);
  EXPECT_NEAR(m.target_mean, y_mean, 1e-5 * std::max(1.0, std::abs(y_mean)));
  EXPECT_NEAR(m.weight_mean, info.weight_mean, 1e-6);
  EXPECT_NEAR(m.q_mean, q_mean, 1e-5 * std::max(1.0, std::abs(q_mean)));
  EXPECT_NEAR(m.critic_loss, critic_loss / N, 2e-5 * std::max(1.0, std::abs(critic_loss / N)));
  ExpectClose(agent.critics().grads(), critic_grad, 2e-5 * MaxAbs(critic_grad), 1e-4,
              "critic grad");
  ExpectClose(agent.critics().params(), critic_after, 1e-7, 1e-5, "critic params after Adam");
  // Member 1 has no masked-in row: its two critics get no gradient and do not move.
  for (int k : {2, 3}) {
    EXPECT_TRUE(MemberUnchanged(md.critic_shape, s.critic_f, agent.critics().params(), k)) << k;
  }
  for (int k : {0, 1, 4, 5}) {
    EXPECT_FALSE(MemberUnchanged(md.critic_shape, s.critic_f, agent.critics().params(), k)) << k;
  }

  // (3) actors through the updated critics.
  const Vec critic_post = ToDouble(agent.critics().params());
  std::vector<float> eps_a(static_cast<size_t>(N) * B * A);
  kernels::FillStandardNormal({seed, StreamPurpose::kActorNoise, 0}, static_cast<uint64_t>(t),
                              int64_t{N} * B, A, eps_a);
  Vec log_pi;
  const double a_loss = RefActorLoss(md, s.actor, critic_post, batch, eps_a, alpha, &log_pi);
  EXPECT_NEAR(m.actor_loss, a_loss / N, 1e-5 * std::max(1.0, std::abs(a_loss / N)));
  EXPECT_NEAR(m.log_pi_mean, test::MeanOf(log_pi), 1e-5 * std::max(1.0, std::abs(test::MeanOf(log_pi))));
  const Vec g_fd = CentralDifferences(
      [&](const Vec& phi) { return RefActorLoss(md, phi, critic_post, batch, eps_a, alpha); },
      s.actor, 1e-6);
  EXPECT_GT(MaxAbs(g_fd), 1e-3);
  const Vec g_agent = test::GradFromAdamMoment(agent.actor().adam_state().m, s.actor_m);
  ExpectClose(g_agent, g_fd, 1e-4 * MaxAbs(g_fd), 1e-3, "actor grad vs finite differences");
  Vec actor_after = s.actor, am = s.actor_m, av = s.actor_v;
  AdamDouble({.lr = c.actor_lr}, s.actor_step + 1, actor_after, am, av, g_fd);
  ExpectClose(agent.actor().params(), actor_after, 1e-7, 1e-5, "actor params after Adam");
  EXPECT_TRUE(MemberUnchanged(md.actor_shape, s.actor_f, agent.actor().params(), 1));
  EXPECT_FALSE(MemberUnchanged(md.actor_shape, s.actor_f, agent.actor().params(), 0));
  EXPECT_FALSE(MemberUnchanged(md.actor_shape, s.actor_f, agent.actor().params(), 2));

  // (4) log α: gradient −Σ_b m (log π_i + H̄)/(Σ m + 1), Adam at alpha_lr; the loss is
  // log α_i times it (log α, not α).
  const double h_bar = c.target_entropy.value_or(-static_cast<double>(A));
  Vec la = ToDouble(s.log_alpha), g_alpha(N, 0.0);
  double alpha_loss = 0;
  for (int i = 0; i < N; ++i) {
    for (int b = 0; b < B; ++b) {
      g_alpha[i] -= Mask(batch, b, i) * (log_pi[size_t(i) * B + b] + h_bar) / denom[i];
    }
    alpha_loss += la[i] * g_alpha[i] / N;
  }
  EXPECT_EQ(g_alpha[1], 0.0);
  AdamDouble({.lr = c.alpha_lr}, ++alpha_model.step, la, alpha_model.m, alpha_model.v, g_alpha);
  ExpectClose(agent.log_alpha(), la, 1e-7, 1e-6, "log alpha after Adam");
  EXPECT_EQ(agent.log_alpha()[1], s.log_alpha[1]);
  EXPECT_NE(agent.log_alpha()[0], s.log_alpha[0]);
  EXPECT_NEAR(m.alpha_loss, alpha_loss, 1e-6 * std::max(1.0, std::abs(alpha_loss)));
  double alpha_mean = 0;
  for (float l : agent.log_alpha()) alpha_mean += std::exp(double{l}) / N;
  EXPECT_NEAR(m.alpha, alpha_mean, 1e-12);

  // (5) Polyak on all 2N targets.
  ExpectClose(agent.critics().target_params(), test::Polyak(s.target, agent.critics().params(), c.tau),
              1e-7, 1e-6, "targets after Polyak");

  // (6) metrics.
  const std::vector<std::string> names = {"critic_loss", "actor_loss",  "alpha_loss",
                                          "alpha",       "qf_mean",     "target_mean",
                                          "weight_mean", "log_pi_mean"};
  EXPECT_EQ(agent.MetricNames(), names);
  const std::vector<double> values = {m.critic_loss, m.actor_loss,  m.alpha_loss,
                                      m.alpha,       m.q_mean,      m.target_mean,
                                      m.weight_mean, m.log_pi_mean};
  EXPECT_EQ(metrics.size(), names.size());
  for (size_t i = 0; i < std::min(metrics.size(), names.size()); ++i) {
    EXPECT_EQ(std::string(metrics[i].name), names[i]);
    EXPECT_EQ(metrics[i].value, values[i]) << names[i];
  }
  return info;
}

std::vector<CheckedInfo> RunChecked(const SunriseCase& c, uint64_t seed, int updates) {
  core::ThreadPool pool(1);
  Sunrise agent(c, Dims(c, 2, 3, seed));
  AlphaModel alpha_model;
  std::vector<CheckedInfo> infos;
  for (int u = 0; u < updates; ++u) {
    const std::vector<float> obs = RandomObs(2, 100 + u);
    std::vector<float> actions(2 * kAct);
    const std::vector<uint8_t> starts = {uint8_t(u == 0), 0};
    agent.Act(pool, {obs.data(), 2, kObs}, starts, {actions.data(), 2, kAct});
    infos.push_back(CheckedUpdate(agent, pool, MakeBatch(c.batch_size, 500 + u), alpha_model, seed));
    if (::testing::Test::HasFailure()) break;
  }
  return infos;
}

// ---------------------------------------------------------------------------------------------
// 1: insertion masks.

TEST(SunriseMasks, ReplayOfTheMaskStream) {
  for (double p : {0.5, 0.2}) {
    SunriseCase c = SmallSunrise();
    c.mask_probability = p;
    Sunrise agent(c, Dims(c, 1, 1, kSeed));
    EXPECT_EQ(agent.insertion_mask_width(), kN);
    core::RngStream rng(kSeed, StreamPurpose::kBootstrapMask, 1);
    int forced = 0;
    for (int call = 0; call < 4; ++call) {
      const int rows = 5 + call * 7;
      std::vector<uint8_t> masks(static_cast<size_t>(rows) * kN, 7);
      agent.DrawInsertionMasks(rows, masks);
      for (int r = 0; r < rows; ++r) {
        std::vector<uint8_t> expected(kN);
        bool any = false;
        for (int i = 0; i < kN; ++i) {
          expected[i] = rng.Uniform() < p ? 1 : 0;
          any = any || expected[i];
        }
        if (!any) {
          expected[rng.UniformInt(kN)] = 1;
          ++forced;
        }
        int ones = 0;
        for (int i = 0; i < kN; ++i) {
          EXPECT_EQ(masks[r * kN + i], expected[i]) << "p " << p << " call " << call << " row " << r;
          ones += masks[r * kN + i];
        }
        EXPECT_GE(ones, 1);
      }
    }
    EXPECT_GT(forced, 0) << p;  // the all-zero fix-up happened
  }
  Sunrise agent(SmallSunrise(), Dims(SmallSunrise(), 1, 1, kSeed));
  std::vector<uint8_t> wrong(2 * kN + 1);
  EXPECT_THROW(agent.DrawInsertionMasks(2, wrong), core::Error);
}

// ---------------------------------------------------------------------------------------------
// 2: the update.

TEST(SunriseUpdate, MatchesReferenceSmallTemperature) {
  const std::vector<CheckedInfo> infos = RunChecked(SmallSunrise(8, 0.5), kSeed, 2);
  ASSERT_EQ(infos.size(), 2u);
  for (const CheckedInfo& i : infos) {
    EXPECT_GT(i.weight_mean, 0.55);  // visibly not 0.5 ...
    EXPECT_LT(i.weight_mean, 0.999);  // ... nor 1
  }
}

TEST(SunriseUpdate, MatchesReferenceLargeTemperatureOtherNetworks) {
  SunriseCase c = SmallSunrise(7, 40.0);
  c.actor_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kCrelu,
                     .layer_norm = true};
  c.critic_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kRelu,
                      .layer_norm = false};
  c.target_entropy = -0.5;
  const std::vector<CheckedInfo> infos = RunChecked(c, kSeed + 1, 2);
  ASSERT_EQ(infos.size(), 2u);
  for (const CheckedInfo& i : infos) EXPECT_LT(i.weight_mean, 0.7);
}

TEST(SunriseUpdate, BatchWithoutMasksIsRefused) {
  const SunriseCase c = SmallSunrise();
  core::ThreadPool pool(1);
  Sunrise agent(c, Dims(c, 1, 1, kSeed));
  const SampledBatch no_masks = test::MakeBatch(c.batch_size, kObs, kAct, 3);
  ASSERT_EQ(no_masks.mask_width, 0);
  EXPECT_THROW(agent.Update(pool, no_masks), core::Error);
  EXPECT_EQ(agent.num_updates(), 0);
}

TEST(SunriseUpdate, DefaultsAndTargetsStartAsCopies) {
  const SunriseConfig d;
  EXPECT_EQ(d.num_members, 5);
  EXPECT_EQ(d.temperature, 20.0);
  EXPECT_EQ(d.ucb_lambda, 1.0);
  EXPECT_EQ(d.mask_probability, 0.5);
  EXPECT_EQ(d.init_alpha, 1.0);
  EXPECT_EQ(d.actor_network.activation, Activation::kRelu);
  EXPECT_FALSE(d.actor_network.layer_norm);
  Sunrise agent(SmallSunrise(), Dims(SmallSunrise(), 1, 1, kSeed));
  EXPECT_TRUE(SameBytes(agent.critics().params(), agent.critics().target_params()));
  for (float la : agent.log_alpha()) EXPECT_EQ(la, static_cast<float>(std::log(0.6)));
}

// ---------------------------------------------------------------------------------------------
// 3: acting.

// Member i's sample for env e at this step, from env e's stream in member order: a [N x E x A].
Vec RefProposals(const Model& md, const Vec& actor, const std::vector<float>& obs, int E,
                 std::vector<core::RngStream>& noise) {
  std::vector<float> eps(static_cast<size_t>(md.N) * E * md.A);
  for (int e = 0; e < E; ++e) {
    for (int i = 0; i < md.N; ++i) {
      for (int j = 0; j < md.A; ++j) {
        eps[(static_cast<size_t>(i) * E + e) * md.A + j] = static_cast<float>(noise[e].Normal());
      }
    }
  }
  Vec a;
  md.Sample(actor, obs.data(), E, eps.data(), a);
  return a;
}

TEST(SunriseAct, UcbPicksTheBestMemberOverTheOnlineCritics) {
  for (double lambda : {1.0, 8.0}) {
    SCOPED_TRACE("lambda " + std::to_string(lambda));
    SunriseCase c = SmallSunrise();
    c.ucb_lambda = lambda;
    const Model md(c);
    constexpr int kEnvs = 5;
    core::ThreadPool pool(1);
    Sunrise agent(c, Dims(c, kEnvs, 2, kSeed));
    std::vector<core::RngStream> noise;
    for (int e = 0; e < kEnvs; ++e) noise.emplace_back(kSeed, StreamPurpose::kPolicyNoise, e);
    int std_mattered = 0;
    std::set<int> chosen;
    for (int st = 0; st < 8; ++st) {
      if (st == 3) agent.Update(pool, MakeBatch(c.batch_size, 8));
      const std::vector<float> obs = RandomObs(kEnvs, 900 + st);
      std::vector<uint8_t> starts(kEnvs, st == 0 ? 1 : 0);
      std::vector<float> actions(kEnvs * kAct);
      agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
      const Vec a = RefProposals(md, ToDouble(agent.actor().params()), obs, kEnvs, noise);
      const Vec critic = ToDouble(agent.critics().params());
      const std::span<const int> members = agent.last_acting_members();
      ASSERT_EQ(members.size(), size_t(kEnvs));
      for (int e = 0; e < kEnvs; ++e) {
        int best = -1, best_mean = -1;
        double best_score = -INFINITY, best_mean_score = -INFINITY;
        std::vector<double> scores;
        for (int i = 0; i < md.N; ++i) {
          const Vec x = ConcatInput(&obs[e * kObs], Vec(&a[(size_t(i) * kEnvs + e) * kAct],
                                                        &a[(size_t(i) * kEnvs + e) * kAct] + kAct),
                                    1, 1, kObs, kAct);
          const Vec q = test::RefForward(md.critic_shape, critic, x, InputMode::kShared, 1);
          const double mean = test::MeanOf(q);
          double var = 0;
          for (double v : q) var += (v - mean) * (v - mean) / double(q.size());
          const double score = mean + lambda * std::sqrt(var);
          scores.push_back(score);
          if (score > best_score) best_score = score, best = i;
          if (mean > best_mean_score) best_mean_score = mean, best_mean = i;
        }
        std::sort(scores.begin(), scores.end());
        if (scores[md.N - 1] - scores[md.N - 2] < 1e-6) continue;  // a near tie: either is fine
        EXPECT_EQ(members[e], best) << "env " << e << " step " << st;
        std_mattered += best != best_mean;
        chosen.insert(members[e]);
        for (int j = 0; j < kAct; ++j) {
          EXPECT_NEAR(actions[e * kAct + j], a[(size_t(members[e]) * kEnvs + e) * kAct + j], 1e-5);
        }
      }
    }
    EXPECT_GT(chosen.size(), 1u);
    if (lambda > 2) {
      EXPECT_GT(std_mattered, 0);  // the std term changes choices
    }
  }
}

TEST(SunriseAct, LambdaZeroKeepsOneMemberPerEpisode) {
  SunriseCase c = SmallSunrise();
  c.ucb_lambda = 0;
  const Model md(c);
  constexpr int kEnvs = 3;
  core::ThreadPool pool(1);
  Sunrise agent(c, Dims(c, kEnvs, 2, kSeed));
  std::vector<core::RngStream> noise, schedule;
  for (int e = 0; e < kEnvs; ++e) {
    noise.emplace_back(kSeed, StreamPurpose::kPolicyNoise, e);
    schedule.emplace_back(kSeed, StreamPurpose::kHeadSchedule, e);
  }
  std::vector<int> expected_member(kEnvs, -1);
  std::set<int> seen;
  int changes_within_episode = 0;
  for (int st = 0; st < 30; ++st) {
    const std::vector<float> obs = RandomObs(kEnvs, 300 + st);
    // env 0 starts an episode every 4 steps, env 1 only once, env 2 every other step.
    const std::vector<uint8_t> starts = {uint8_t(st % 4 == 0), uint8_t(st == 0),
                                         uint8_t(st % 2 == 0)};
    std::vector<float> actions(kEnvs * kAct);
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    const Vec a = RefProposals(md, ToDouble(agent.actor().params()), obs, kEnvs, noise);
    for (int e = 0; e < kEnvs; ++e) {
      const int before = expected_member[e];
      if (starts[e] || st == 0) expected_member[e] = static_cast<int>(schedule[e].UniformInt(kN));
      EXPECT_EQ(agent.last_acting_members()[e], expected_member[e]) << "env " << e << " step " << st;
      if (!starts[e]) changes_within_episode += agent.last_acting_members()[e] != before;
      seen.insert(agent.last_acting_members()[e]);
      for (int j = 0; j < kAct; ++j) {
        EXPECT_NEAR(actions[e * kAct + j], a[(size_t(expected_member[e]) * kEnvs + e) * kAct + j],
                    1e-5);
      }
    }
  }
  EXPECT_EQ(changes_within_episode, 0);
  EXPECT_EQ(seen.size(), size_t(kN));
}

// ---------------------------------------------------------------------------------------------
// 4: evaluation.

TEST(SunriseEval, MeanOverMembersOfTanhMu) {
  const SunriseCase c = SmallSunrise();
  const Model md(c);
  core::ThreadPool pool(1);
  Sunrise agent(c, Dims(c, 1, 4, kSeed));
  for (int call = 0; call < 2; ++call) {
    if (call == 1) agent.Update(pool, MakeBatch(c.batch_size, 3));
    const std::vector<float> obs = RandomObs(4, 50 + call);
    std::vector<float> actions(4 * kAct), again(4 * kAct);
    agent.ActEval(pool, {obs.data(), 4, kObs}, {actions.data(), 4, kAct});
    agent.ActEval(pool, {obs.data(), 4, kObs}, {again.data(), 4, kAct});
    EXPECT_TRUE(SameBytes(actions, again));
    const Vec out = md.ActorOut(ToDouble(agent.actor().params()), obs.data(), 4);
    Vec expected(4 * kAct, 0.0), member0(4 * kAct);
    for (int i = 0; i < kN; ++i) {
      for (int r = 0; r < 4; ++r) {
        for (int j = 0; j < kAct; ++j) {
          const double t = std::tanh(out[(size_t(i) * 4 + r) * 2 * kAct + j]);
          expected[r * kAct + j] += t / kN;
          if (i == 0) member0[r * kAct + j] = t;
        }
      }
    }
    ExpectClose(actions, expected, 1e-6, 0, "mean tanh(mu), call " + std::to_string(call));
    EXPECT_GT(MaxAbs([&] {
                Vec d(expected.size());
                for (size_t k = 0; k < d.size(); ++k) d[k] = expected[k] - member0[k];
                return d;
              }()),
              1e-3);  // the members differ: the mean is not one member's action
  }
}

// ---------------------------------------------------------------------------------------------
// 5: determinism, checkpoints, divergence.

struct AgentRun {
  std::vector<float> critic, target, actor, actions, log_alpha;
  std::vector<double> metrics;
  std::vector<int> members;
  std::vector<uint8_t> masks;
};

AgentRun RunAgent(const SunriseCase& c, int threads, uint64_t seed) {
  core::ThreadPool pool(threads);
  constexpr int kEnvs = 3;
  Sunrise agent(c, Dims(c, kEnvs, 4, seed));
  AgentRun run;
  for (int u = 0; u < 4; ++u) {
    const std::vector<float> obs = RandomObs(kEnvs, 40 + u);
    std::vector<float> actions(kEnvs * kAct);
    const std::vector<uint8_t> starts = {uint8_t(u == 0), 0, 1};
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    run.actions.insert(run.actions.end(), actions.begin(), actions.end());
    run.members.insert(run.members.end(), agent.last_acting_members().begin(),
                       agent.last_acting_members().end());
    std::vector<uint8_t> masks(kEnvs * kN);
    agent.DrawInsertionMasks(kEnvs, masks);
    run.masks.insert(run.masks.end(), masks.begin(), masks.end());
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
  run.log_alpha = Copy(agent.log_alpha());
  return run;
}

TEST(SunriseDeterminism, ThreadCountDoesNotChangeAnything) {
  for (double lambda : {1.0, 0.0}) {
    SCOPED_TRACE("lambda " + std::to_string(lambda));
    SunriseCase c = SmallSunrise();
    c.ucb_lambda = lambda;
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
      EXPECT_TRUE(SameBytes(one.log_alpha, other.log_alpha));
      EXPECT_EQ(one.members, other.members);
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
    EXPECT_NE(one.masks, seed2.masks);
  }
}

TEST(SunriseCheckpoint, LoadedAgentContinuesExactly) {
  for (double lambda : {1.0, 0.0}) {
    SCOPED_TRACE("lambda " + std::to_string(lambda));
    SunriseCase c = SmallSunrise(7);
    c.ucb_lambda = lambda;
    core::ThreadPool pool(2);
    constexpr int kEnvs = 3;
    const auto path = std::filesystem::temp_directory_path() /
                      fmt::format("sunrise_agent_{}.pbac", ::getpid());
    const auto step = [&](Sunrise& agent, int u, std::vector<float>& trace) {
      const std::vector<float> obs = RandomObs(kEnvs, 40 + u);
      std::vector<float> actions(kEnvs * kAct), eval(4 * kAct);
      const std::vector<uint8_t> starts = {uint8_t(u % 4 == 0), 0, uint8_t(u % 3 == 0)};
      agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
      for (int m : agent.last_acting_members()) trace.push_back(static_cast<float>(m));
      std::vector<uint8_t> masks(5 * kN);
      agent.DrawInsertionMasks(5, masks);
      for (uint8_t m : masks) trace.push_back(m);
      for (const Metric& m : agent.Update(pool, MakeBatch(c.batch_size, 60 + u))) {
        trace.push_back(static_cast<float>(m.value));
      }
      const std::vector<float> eval_obs = RandomObs(4, 90 + u);
      agent.ActEval(pool, {eval_obs.data(), 4, kObs}, {eval.data(), 4, kAct});
      trace.insert(trace.end(), actions.begin(), actions.end());
      trace.insert(trace.end(), eval.begin(), eval.end());
    };
    Sunrise saved(c, Dims(c, kEnvs, 4, kSeed));
    std::vector<float> ignored;
    for (int u = 0; u < 5; ++u) step(saved, u, ignored);
    {
      core::CheckpointWriter w;
      saved.SaveState(w, "agent");
      w.Commit(path);
    }
    Sunrise loaded(c, Dims(c, kEnvs, 4, kSeed));
    loaded.LoadState(core::CheckpointReader::Open(path), "agent");
    EXPECT_EQ(loaded.num_updates(), 5);
    // The mask stream continues where it was saved.
    std::vector<uint8_t> m_saved(9 * kN), m_loaded(9 * kN);
    saved.DrawInsertionMasks(9, m_saved);
    loaded.DrawInsertionMasks(9, m_loaded);
    EXPECT_EQ(m_saved, m_loaded);
    std::vector<float> trace_saved, trace_loaded;
    for (int u = 5; u < 9; ++u) {
      step(saved, u, trace_saved);
      step(loaded, u, trace_loaded);
    }
    EXPECT_TRUE(SameBytes(trace_saved, trace_loaded));
    EXPECT_TRUE(SameBytes(saved.critics().params(), loaded.critics().params()));
    EXPECT_TRUE(SameBytes(saved.critics().target_params(), loaded.critics().target_params()));
    EXPECT_TRUE(SameBytes(saved.actor().params(), loaded.actor().params()));
    EXPECT_TRUE(SameBytes(saved.log_alpha(), loaded.log_alpha()));
    Sunrise fresh(c, Dims(c, kEnvs, 4, kSeed));
    std::vector<uint8_t> m_fresh(9 * kN);
    fresh.DrawInsertionMasks(9, m_fresh);
    std::vector<float> trace_fresh;
    for (int u = 5; u < 9; ++u) step(fresh, u, trace_fresh);
    EXPECT_FALSE(SameBytes(trace_saved, trace_fresh));
    std::filesystem::remove(path);
  }
}

TEST(SunriseDivergence, NonFiniteRewardThrowsNumerical) {
  const SunriseCase c = SmallSunrise(6);
  ExpectNonFiniteRewardDiverges([&] { return Sunrise(c, Dims(c, 1, 1, kSeed)); },
                                [&](uint64_t salt) { return MakeBatch(c.batch_size, salt); },
                                "critic loss");
}

TEST(SunriseConfigValidation, BadValuesThrowUsageNamingTheKey) {
  const std::vector<std::pair<const char*, std::function<void(SunriseCase&)>>> cases = {
      {"model.num_members", [](SunriseCase& c) { c.num_members = 0; }},
      {"model.temperature", [](SunriseCase& c) { c.temperature = -1; }},
      {"model.ucb_lambda", [](SunriseCase& c) { c.ucb_lambda = -0.5; }},
      {"model.mask_probability", [](SunriseCase& c) { c.mask_probability = 0; }},
      {"training.gamma", [](SunriseCase& c) { c.gamma = 1.0; }},
      {"model.alpha_lr", [](SunriseCase& c) { c.alpha_lr = 0; }},
      {"model.init_alpha", [](SunriseCase& c) { c.init_alpha = 0; }},
      {"model.target_entropy", [](SunriseCase& c) { c.target_entropy = std::nan(""); }},
  };
  for (const auto& [key, set] : cases) {
    SunriseCase c = SmallSunrise();
    set(c);
    SCOPED_TRACE(key);
    try {
      Sunrise agent(c, Dims(c, 1, 1, kSeed));
      ADD_FAILURE() << "no error";
    } catch (const core::Error& e) {
      EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
      EXPECT_TRUE(Contains(e.what(), std::string(key) + " = ")) << e.what();
    }
  }
}

}  // namespace
}  // namespace pbac::agents
