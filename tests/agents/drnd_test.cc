// agents/drnd.h: DRND on SAC (algorithms.md §5, §3), checked against independent
// double-precision computations:
// - DrndBonus on the §5 test vector (and with a member stride wider than the output);
// - one update: the bonus b(s', a') from the frozen targets and the predictor (reference
//   forwards), the penalized Bellman target y = r + γ(1 − d)(min Q̄ − α log π − λ_c b), the
//   critic loss, gradient and Adam step, last_bonus_mean; bonus_sign = exploration flips it;
//   SAC's actor loss without a bonus term;
// - the predictor step: its target member c from (seed, kMemberDraw, 1), the loss
//   mean_{b,j}(f − g_c)², the predictor's Adam step; the target nets never change;
// - metric names, checkpoints, thread-count determinism.
#include "agents/drnd.h"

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
constexpr uint64_t kSeed = 24681357;

SampledBatch MakeBatch(int B, uint64_t salt) { return test::MakeBatch(B, kObs, kAct, salt); }
std::vector<float> RandomObs(int rows, uint64_t salt) { return test::RandomObs(rows, kObs, salt); }

using DrndCase = test::WithBatch<DrndConfig, 6>;

// Tiny networks; every coefficient off its default so each one is visible.
DrndCase SmallDrnd(int B = 6) {
  DrndCase c;
  c.batch_size = B;
  c.gamma = 0.9;
  c.tau = 0.3;
  c.init_alpha = 0.6;
  c.actor_lr = 2e-3;
  c.critic_lr = 1e-3;
  c.alpha_lr = 1e-2;
  c.actor_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kRelu,
                     .layer_norm = false};
  c.critic_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kCrelu,
                      .layer_norm = true};
  c.bonus_targets = 3;
  c.bonus_dim = 4;
  c.bonus_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kRelu,
                     .layer_norm = true};
  c.scale_factor = 0.6;
  c.bonus_coef = 0.7;
  c.predictor_lr = 3e-3;
  return c;
}

AgentDims Dims(const DrndCase& c, int envs, int eval_rows, uint64_t seed) {
  return test::DimsFor(c, kObs, kAct, envs, eval_rows, seed);
}

// ---------------------------------------------------------------------------------------------
// 1: the bonus.

// §5 written out: per output j, μ_j and the biased variance over the targets; fst, snd, b.
struct RefBonusTerms {
  double fst = 0, snd = 0, b = 0;
};
RefBonusTerms RefBonus(const Vec& f, const std::vector<Vec>& g, double scale_factor) {
  const int D = static_cast<int>(f.size()), N = static_cast<int>(g.size());
  RefBonusTerms r;
  for (int j = 0; j < D; ++j) {
    double mu = 0, b2 = 0;
    for (int n = 0; n < N; ++n) {
      mu += g[n][j] / N;
      b2 += g[n][j] * g[n][j] / N;
    }
    r.fst += (f[j] - mu) * (f[j] - mu);
    const double var = b2 - mu * mu;
    const double ratio = var > 0 ? std::abs(f[j] * f[j] - mu * mu) / var : 1.0;
    r.snd += std::sqrt(std::clamp(ratio, 1e-3, 1.0)) / D;
  }
  r.b = scale_factor * r.fst + (1 - scale_factor) * r.snd;
  return r;
}

TEST(DrndBonus, SpecTestVector) {
  const float f[2] = {0.5f, -0.2f};
  const float g[6] = {0.1f, 0.3f, 0.4f, -0.5f, -0.2f, 0.0f};
  const double b = DrndBonus(f, g, /*member_stride=*/2, /*num_targets=*/3, /*dim=*/2, 0.9);
  EXPECT_NEAR(b, 0.2385714, 1e-6);
  const RefBonusTerms r = RefBonus({0.5, -0.2}, {{0.1, 0.3}, {0.4, -0.5}, {-0.2, 0.0}}, 0.9);
  EXPECT_NEAR(r.fst, 0.1777778, 1e-6);
  EXPECT_NEAR(r.snd, 0.7857143, 1e-6);
  EXPECT_NEAR(r.b, 0.2385714, 1e-6);
  EXPECT_NEAR(b, r.b, 1e-7);
  // α_d = 1 and 0 pick fst and snd alone.
  EXPECT_NEAR(DrndBonus(f, g, 2, 3, 2, 1.0), 0.1777778, 1e-6);
  EXPECT_NEAR(DrndBonus(f, g, 2, 3, 2, 0.0), 0.7857143, 1e-6);
}

TEST(DrndBonus, MemberStrideWiderThanTheOutput) {
  // The same targets as member rows of a [3 x 4 x 2] layout (the agent's [N x B x D]): row 2.
  const float f[2] = {0.5f, -0.2f};
  std::vector<float> g(3 * 4 * 2, 100.0f);
  const float rows[3][2] = {{0.1f, 0.3f}, {0.4f, -0.5f}, {-0.2f, 0.0f}};
  for (int n = 0; n < 3; ++n) {
    for (int j = 0; j < 2; ++j) g[(n * 4 + 2) * 2 + j] = rows[n][j];
  }
  EXPECT_NEAR(DrndBonus(f, &g[2 * 2], /*member_stride=*/8, 3, 2, 0.9), 0.2385714, 1e-6);
  // Equal targets: zero variance counts as ratio 1 (snd = 1).
  const float same[6] = {0.2f, 0.1f, 0.2f, 0.1f, 0.2f, 0.1f};
  const double fst = 0.3 * 0.3 + 0.3 * 0.3;
  EXPECT_NEAR(DrndBonus(f, same, 2, 3, 2, 0.9), 0.9 * fst + 0.1 * 1.0, 1e-6);
}

// ---------------------------------------------------------------------------------------------
// 2, 3: the update and the predictor step.

struct Model {
  DrndConfig c;
  int S = kObs, A = kAct, N = 0, NB = 0, D = 0;
  kernels::EnsembleMlpShape actor_shape, critic_shape, targets_shape, predictor_shape;
  explicit Model(const DrndConfig& config)
      : c(config), N(config.num_critics), NB(config.bonus_targets), D(config.bonus_dim) {
    actor_shape = config.actor_network.Shape(1, S, 2 * A);
    critic_shape = config.critic_network.Shape(N, S + A, 1);
    targets_shape = config.bonus_network.Shape(NB, S + A, D);
    predictor_shape = config.bonus_network.Shape(1, S + A, D);
  }
  Vec Sample(const Vec& actor, const float* obs, int rows, const float* eps, Vec& a) const {
    const Vec out = RefForward(actor_shape, actor, Vec(obs, obs + size_t(rows) * S),
                               InputMode::kShared, rows);
    a.assign(size_t(rows) * A, 0.0);
    Vec log_pi(rows);
    for (int b = 0; b < rows; ++b) {
      log_pi[b] = SquashedSample(&out[size_t(b) * 2 * A], A, &eps[size_t(b) * A], &a[size_t(b) * A]);
    }
    return log_pi;
  }
  Vec CriticQ(const Vec& params, const float* obs, const Vec& actions, int B) const {
    return RefForward(critic_shape, params, ConcatInput(obs, actions, B, 1, S, A),
                      InputMode::kShared, B);
  }
  // b(s_b, a_b) [B] from the targets' and the predictor's reference forwards.
  Vec Bonus(const Vec& targets, const Vec& predictor, const float* obs, const Vec& actions,
            int B) const {
    const Vec x = ConcatInput(obs, actions, B, 1, S, A);
    const Vec g = RefForward(targets_shape, targets, x, InputMode::kShared, B);  // [NB x B x D]
    const Vec f = RefForward(predictor_shape, predictor, x, InputMode::kShared, B);
    Vec bonus(B);
    for (int b = 0; b < B; ++b) {
      std::vector<Vec> gs(NB);
      for (int n = 0; n < NB; ++n) {
        gs[n].assign(&g[(size_t(n) * B + b) * D], &g[(size_t(n) * B + b) * D] + D);
      }
      bonus[b] = RefBonus(Vec(&f[size_t(b) * D], &f[size_t(b) * D] + D), gs, c.scale_factor).b;
    }
    return bonus;
  }
};

struct Snapshot {
  Vec critic, target, actor, critic_m, critic_v, predictor, bonus_targets;
  std::vector<float> bonus_targets_f;
  int64_t critic_step = 0;
  float log_alpha = 0;
};

Snapshot Take(Drnd& agent) {
  Snapshot s;
  s.critic = ToDouble(agent.critics().params());
  s.target = ToDouble(agent.critics().target_params());
  s.actor = ToDouble(agent.actor().params());
  s.critic_m = ToDouble(agent.critics().adam_state().m);
  s.critic_v = ToDouble(agent.critics().adam_state().v);
  s.critic_step = agent.critics().adam_state().step;
  s.predictor = ToDouble(agent.predictor_params());
  s.bonus_targets = ToDouble(agent.target_params());
  s.bonus_targets_f = Copy(agent.target_params());
  s.log_alpha = agent.temperature().log_alpha()[0];
  return s;
}

// What the test carries across updates: the predictor-target stream and the predictor's Adam.
struct CrossUpdateModel {
  explicit CrossUpdateModel(uint64_t seed) : draws(seed, StreamPurpose::kMemberDraw, 1) {}
  core::RngStream draws;
  Vec pm, pv;
  int64_t pstep = 0;
};

struct RefTargetTerms {
  Vec y, bonus, not_done;
};

// y_b = r_b + γ(1 − d_b)(min_k Q̄_k(s', a') − α log π(a'|s') ∓ λ_c b(s', a')).
RefTargetTerms RefTarget(const Model& md, const Snapshot& s, const SampledBatch& batch, int64_t t,
                         uint64_t seed, BonusSign sign) {
  const int B = static_cast<int>(batch.batch_size);
  std::vector<float> eps(size_t(B) * md.A);
  kernels::FillStandardNormal({seed, StreamPurpose::kTargetNoise, 0}, uint64_t(t), B, md.A, eps);
  Vec a;
  const Vec log_pi = md.Sample(s.actor, batch.next_obs.data(), B, eps.data(), a);
  const Vec q = md.CriticQ(s.target, batch.next_obs.data(), a, B);
  RefTargetTerms r;
  r.bonus = md.Bonus(s.bonus_targets, s.predictor, batch.next_obs.data(), a, B);
  const double alpha = std::exp(double{s.log_alpha});
  const double lambda = sign == BonusSign::kPenalty ? md.c.bonus_coef : -md.c.bonus_coef;
  r.y.resize(B);
  r.not_done.resize(B);
  for (int b = 0; b < B; ++b) {
    double q_min = INFINITY;
    for (int k = 0; k < md.N; ++k) q_min = std::min(q_min, q[size_t(k) * B + b]);
    r.not_done[b] = batch.terminated[b] ? 0.0 : 1.0;
    r.y[b] = double{batch.reward[b]} +
             md.c.gamma * r.not_done[b] * (q_min - alpha * log_pi[b] - lambda * r.bonus[b]);
  }
  return r;
}

// SAC's actor loss mean_b[α log π − min_k Q_k] (no bonus term).
double RefActorLoss(const Model& md, const Vec& actor, const Vec& critic,
                    const SampledBatch& batch, const std::vector<float>& eps, double alpha) {
  const int B = static_cast<int>(batch.batch_size);
  Vec a;
  const Vec log_pi = md.Sample(actor, batch.obs.data(), B, eps.data(), a);
  const Vec q = md.CriticQ(critic, batch.obs.data(), a, B);
  double loss = 0;
  for (int b = 0; b < B; ++b) {
    double q_min = INFINITY;
    for (int k = 0; k < md.N; ++k) q_min = std::min(q_min, q[size_t(k) * B + b]);
    loss += alpha * log_pi[b] - q_min;
  }
  return loss / B;
}

// `c` is the agent's config (Sac::config() holds only the SAC part).
void CheckedUpdate(Drnd& agent, const DrndCase& c, core::ThreadPool& pool,
                   const SampledBatch& batch, CrossUpdateModel& model, uint64_t seed) {
  const Model md(c);
  const int B = static_cast<int>(batch.batch_size), N = md.N, D = md.D;
  const Snapshot s = Take(agent);
  const int64_t t = agent.num_updates();
  SCOPED_TRACE("update " + std::to_string(t));

  // Target and critic step.
  const RefTargetTerms rt = RefTarget(md, s, batch, t, seed, c.bonus_sign);
  const Vec a = ToDouble(batch.action);
  const Vec q = md.CriticQ(s.critic, batch.obs.data(), a, B);
  Vec dq(size_t(N) * B);
  double loss = 0;
  for (int k = 0; k < N; ++k) {
    for (int b = 0; b < B; ++b) {
      const double d = q[size_t(k) * B + b] - rt.y[b];
      loss += d * d / B;
      dq[size_t(k) * B + b] = 2 * d / B;
    }
  }
  const Vec grad = RefParamGrad(md.critic_shape, s.critic,
                                ConcatInput(batch.obs.data(), a, B, 1, md.S, md.A),
                                InputMode::kShared, B, dq);
  Vec critic_after = s.critic, cm = s.critic_m, cv = s.critic_v;
  AdamDouble({.lr = c.critic_lr}, s.critic_step + 1, critic_after, cm, cv, grad);

  // Predictor step on (s, a) against target member c.
  const int chosen = static_cast<int>(model.draws.UniformInt(md.NB));
  const Vec x = ConcatInput(batch.obs.data(), a, B, 1, md.S, md.A);
  const Vec g = RefForward(md.targets_shape, s.bonus_targets, x, InputMode::kShared, B);
  const Vec f = RefForward(md.predictor_shape, s.predictor, x, InputMode::kShared, B);
  double p_loss = 0;
  Vec df(size_t(B) * D);
  for (size_t i = 0; i < df.size(); ++i) {
    const double d = f[i] - g[size_t(chosen) * B * D + i];
    p_loss += d * d / (double(B) * D);
    df[i] = 2 * d / (double(B) * D);
  }
  const Vec p_grad = RefParamGrad(md.predictor_shape, s.predictor, x, InputMode::kShared, B, df);
  if (model.pm.empty()) {
    model.pm.assign(s.predictor.size(), 0.0);
    model.pv = model.pm;
  }
  Vec predictor_after = s.predictor;
  AdamDouble({.lr = c.predictor_lr}, ++model.pstep, predictor_after, model.pm, model.pv, p_grad);

  const std::span<const Metric> metrics = agent.Update(pool, batch);
  const SacUpdateMetrics m = agent.last_metrics();

  const double y_mean = MeanOf(rt.y), b_mean = MeanOf(rt.bonus);
  EXPECT_GT(b_mean, 1e-3);  // a visible bonus
  EXPECT_NEAR(agent.last_bonus_mean(), b_mean, 1e-5 * std::max(1.0, b_mean));
  EXPECT_NEAR(m.target_mean, y_mean, 1e-5 * std::max(1.0, std::abs(y_mean)));
  EXPECT_NEAR(m.critic_loss, loss, 2e-5 * std::max(1.0, loss));
  ExpectClose(agent.critics().grads(), grad, 2e-5 * MaxAbs(grad), 1e-4, "critic grad");
  ExpectClose(agent.critics().params(), critic_after, 1e-7, 1e-5, "critic params after Adam");

  // SAC's actor loss, through the updated critics, without the bonus.
  if (m.actor_updated) {
    std::vector<float> eps(size_t(B) * md.A);
    kernels::FillStandardNormal({seed, StreamPurpose::kActorNoise, 0}, uint64_t(t), B, md.A, eps);
    const double al = RefActorLoss(md, s.actor, ToDouble(agent.critics().params()), batch, eps,
                                   std::exp(double{s.log_alpha}));
    EXPECT_NEAR(m.actor_loss, al, 2e-5 * std::max(1.0, std::abs(al)));
  }

  // The predictor step; the targets never move.
  EXPECT_EQ(agent.last_predictor_target(), chosen);
  EXPECT_NEAR(agent.last_predictor_loss(), p_loss, 1e-5 * std::max(1.0, p_loss));
  EXPECT_GT(MaxAbs(p_grad), 1e-4);
  ExpectClose(agent.predictor_params(), predictor_after, 1e-7, 1e-5, "predictor after Adam");
  EXPECT_TRUE(SameBytes(agent.target_params(), s.bonus_targets_f));

  // Metric names and values: SAC's, then bonus_mean and predictor_loss.
  const std::vector<std::string> names = {"critic_loss", "actor_loss",  "alpha_loss",
                                          "alpha",       "qf_mean",     "target_mean",
                                          "log_pi_mean", "bonus_mean",  "predictor_loss"};
  EXPECT_EQ(agent.MetricNames(), names);
  const std::vector<double> values = {m.critic_loss,      m.actor_loss,  m.alpha_loss,
                                      m.alpha,            m.q_mean,      m.target_mean,
                                      m.log_pi_mean,      agent.last_bonus_mean(),
                                      agent.last_predictor_loss()};
  ASSERT_EQ(metrics.size(), names.size());
  for (size_t i = 0; i < names.size(); ++i) {
    EXPECT_EQ(std::string(metrics[i].name), names[i]);
    EXPECT_EQ(metrics[i].value, values[i]) << names[i];
  }
}

void RunCheckedUpdates(const DrndCase& c, uint64_t seed, int updates) {
  core::ThreadPool pool(1);
  Drnd agent(c, Dims(c, 2, 3, seed));
  CrossUpdateModel model(seed);
  const std::vector<float> targets_at_start = Copy(agent.target_params());
  std::vector<int> chosen;
  for (int u = 0; u < updates; ++u) {
    const std::vector<float> predictor = Copy(agent.predictor_params());
    CheckedUpdate(agent, c, pool, MakeBatch(c.batch_size, 500 + u), model, seed);
    if (::testing::Test::HasFailure()) return;
    EXPECT_FALSE(SameBytes(agent.predictor_params(), predictor)) << u;
    chosen.push_back(agent.last_predictor_target());
  }
  EXPECT_TRUE(SameBytes(agent.target_params(), targets_at_start));
  if (updates >= 5) {
    EXPECT_GT(std::set<int>(chosen.begin(), chosen.end()).size(), 1u);
  }
}

TEST(DrndUpdate, PenalizedTargetAndPredictorStepMatchReference) {
  RunCheckedUpdates(SmallDrnd(), kSeed, 6);
}

TEST(DrndUpdate, ExplorationSignAndOtherShapes) {
  DrndCase c = SmallDrnd(5);
  c.bonus_sign = BonusSign::kExploration;
  c.bonus_targets = 4;
  c.bonus_dim = 3;
  c.bonus_network.layer_norm = false;
  c.bonus_network.activation = Activation::kCrelu;
  c.policy_delay = 2;
  RunCheckedUpdates(c, kSeed + 1, 3);
}

// The same agent state and batch with bonus_sign penalty vs exploration: per row the targets
// differ by 2 λ_c γ (1 − d) b(s', a'), so the means by 2 λ_c γ mean((1 − d) b).
TEST(DrndUpdate, ExplorationFlipsTheSignOfTheBonus) {
  DrndCase pen = SmallDrnd(), expl = pen;
  expl.bonus_sign = BonusSign::kExploration;
  core::ThreadPool pool(1);
  Drnd a(pen, Dims(pen, 1, 1, kSeed)), b(expl, Dims(expl, 1, 1, kSeed));
  const Model md(pen);
  const SampledBatch batch = MakeBatch(pen.batch_size, 31);
  const Snapshot s = Take(a);
  const RefTargetTerms rp = RefTarget(md, s, batch, 0, kSeed, BonusSign::kPenalty);
  const RefTargetTerms re = RefTarget(md, s, batch, 0, kSeed, BonusSign::kExploration);
  double expected_gap = 0;
  for (int r = 0; r < pen.batch_size; ++r) {
    const double per_row = 2 * pen.bonus_coef * pen.gamma * rp.not_done[r] * rp.bonus[r];
    EXPECT_NEAR(re.y[r] - rp.y[r], per_row, 1e-9);
    expected_gap += per_row / pen.batch_size;
  }
  EXPECT_GT(expected_gap, 1e-3);
  a.Update(pool, batch);
  b.Update(pool, batch);
  EXPECT_EQ(a.last_bonus_mean(), b.last_bonus_mean());  // the bonus itself is the same
  EXPECT_NEAR(b.last_metrics().target_mean - a.last_metrics().target_mean, expected_gap,
              1e-5 * std::max(1.0, expected_gap));
  EXPECT_NEAR(a.last_metrics().target_mean, MeanOf(rp.y), 1e-5 * std::max(1.0, MeanOf(rp.y)));
}

TEST(DrndUpdate, ZeroBonusCoefIsSac) {
  DrndCase c = SmallDrnd();
  c.bonus_coef = 0;
  core::ThreadPool pool(1);
  Drnd drnd(c, Dims(c, 1, 1, kSeed));
  Sac sac(static_cast<const SacConfig&>(c), Dims(c, 1, 1, kSeed));
  const SampledBatch batch = MakeBatch(c.batch_size, 5);
  drnd.Update(pool, batch);
  sac.Update(pool, batch);
  EXPECT_TRUE(SameBytes(drnd.critics().params(), sac.critics().params()));
  EXPECT_TRUE(SameBytes(drnd.actor().params(), sac.actor().params()));
  EXPECT_GT(drnd.last_bonus_mean(), 0);
}

// ---------------------------------------------------------------------------------------------
// 5: checkpoints and determinism.

struct AgentRun {
  std::vector<float> critic, target, actor, predictor, actions;
  std::vector<double> metrics;
  std::vector<int> chosen;
};

AgentRun RunAgent(const DrndCase& c, int threads, uint64_t seed) {
  core::ThreadPool pool(threads);
  constexpr int kEnvs = 3;
  Drnd agent(c, Dims(c, kEnvs, 4, seed));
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
    run.chosen.push_back(agent.last_predictor_target());
  }
  agent.BeginEvaluation(2);
  const std::vector<float> obs = RandomObs(4, 99);
  std::vector<float> eval(4 * kAct);
  agent.ActEval(pool, {obs.data(), 4, kObs}, {eval.data(), 4, kAct});
  run.actions.insert(run.actions.end(), eval.begin(), eval.end());
  run.critic = Copy(agent.critics().params());
  run.target = Copy(agent.critics().target_params());
  run.actor = Copy(agent.actor().params());
  run.predictor = Copy(agent.predictor_params());
  return run;
}

TEST(DrndDeterminism, ThreadCountDoesNotChangeAnything) {
  DrndCase c = SmallDrnd(160);  // B >= 128: the kernels split rows over threads
  c.actor_network.hidden_dim = 16;
  c.critic_network.hidden_dim = 16;
  c.bonus_network.hidden_dim = 16;
  c.eval_action = SacEvalAction::kSampleMean;
  const AgentRun one = RunAgent(c, 1, kSeed);
  for (int threads : {2, 3}) {
    SCOPED_TRACE("threads " + std::to_string(threads));
    const AgentRun other = RunAgent(c, threads, kSeed);
    EXPECT_TRUE(SameBytes(one.critic, other.critic));
    EXPECT_TRUE(SameBytes(one.target, other.target));
    EXPECT_TRUE(SameBytes(one.actor, other.actor));
    EXPECT_TRUE(SameBytes(one.predictor, other.predictor));
    EXPECT_TRUE(SameBytes(one.actions, other.actions));
    ASSERT_EQ(one.metrics.size(), other.metrics.size());
    EXPECT_EQ(std::memcmp(one.metrics.data(), other.metrics.data(),
                          one.metrics.size() * sizeof(double)),
              0);
    EXPECT_EQ(one.chosen, other.chosen);
  }
  const AgentRun seed2 = RunAgent(c, 1, kSeed + 1);
  EXPECT_FALSE(SameBytes(one.predictor, seed2.predictor));
  EXPECT_FALSE(SameBytes(one.critic, seed2.critic));
}

TEST(DrndCheckpoint, LoadedAgentContinuesExactly) {
  DrndCase c = SmallDrnd(7);
  c.policy_delay = 2;
  c.eval_action = SacEvalAction::kSampleMean;
  core::ThreadPool pool(2);
  constexpr int kEnvs = 3;
  const auto path =
      std::filesystem::temp_directory_path() / fmt::format("drnd_agent_{}.pbac", ::getpid());
  const auto step = [&](Drnd& agent, int u, std::vector<float>& trace) {
    const std::vector<float> obs = RandomObs(kEnvs, 40 + u);
    std::vector<float> actions(kEnvs * kAct), eval(4 * kAct);
    const std::vector<uint8_t> starts = {uint8_t(u % 4 == 0), 0, uint8_t(u % 3 == 0)};
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    for (const Metric& m : agent.Update(pool, MakeBatch(c.batch_size, 60 + u))) {
      trace.push_back(static_cast<float>(m.value));
    }
    trace.push_back(static_cast<float>(agent.last_predictor_target()));
    if (u == 5 || u == 10) agent.BeginEvaluation(u);
    const std::vector<float> eval_obs = RandomObs(4, 90 + u);
    agent.ActEval(pool, {eval_obs.data(), 4, kObs}, {eval.data(), 4, kAct});
    trace.insert(trace.end(), actions.begin(), actions.end());
    trace.insert(trace.end(), eval.begin(), eval.end());
  };
  Drnd saved(c, Dims(c, kEnvs, 4, kSeed));
  std::vector<float> ignored;
  for (int u = 0; u < 7; ++u) step(saved, u, ignored);
  {
    core::CheckpointWriter w;
    saved.SaveState(w, "agent");
    w.Commit(path);
  }
  Drnd loaded(c, Dims(c, kEnvs, 4, kSeed));
  loaded.LoadState(core::CheckpointReader::Open(path), "agent");
  EXPECT_EQ(loaded.num_updates(), 7);
  EXPECT_TRUE(SameBytes(saved.predictor_params(), loaded.predictor_params()));
  EXPECT_TRUE(SameBytes(saved.target_params(), loaded.target_params()));
  EXPECT_EQ(saved.last_bonus_mean(), loaded.last_bonus_mean());
  EXPECT_EQ(saved.last_predictor_loss(), loaded.last_predictor_loss());
  EXPECT_EQ(saved.MetricNames(), loaded.MetricNames());
  std::vector<float> trace_saved, trace_loaded;
  for (int u = 7; u < 12; ++u) {
    step(saved, u, trace_saved);
    step(loaded, u, trace_loaded);
  }
  EXPECT_TRUE(SameBytes(trace_saved, trace_loaded));
  EXPECT_TRUE(SameBytes(saved.critics().params(), loaded.critics().params()));
  EXPECT_TRUE(SameBytes(saved.actor().params(), loaded.actor().params()));
  EXPECT_TRUE(SameBytes(saved.predictor_params(), loaded.predictor_params()));
  Drnd fresh(c, Dims(c, kEnvs, 4, kSeed));
  std::vector<float> trace_fresh;
  for (int u = 7; u < 12; ++u) step(fresh, u, trace_fresh);
  EXPECT_FALSE(SameBytes(trace_saved, trace_fresh));
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace pbac::agents
