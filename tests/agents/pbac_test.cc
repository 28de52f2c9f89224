// agents/pbac.h: the PBAC update's math on tiny synthetic batches, checked against independent
// double-precision computations (algorithms.md §2.3-§2.8, §1.2a, §1.5):
// - Bellman target, critic loss and critic Adam step from the pre-update parameters, through the
//   scalar oracles kernels::ref::EnsembleForward/EnsembleBackward<double> and ref::PbacLoss,
//   with the squashed-Gaussian head, softplus log-prob and Adam of tests/agents/agent_reference.h;
// - actor loss from the post-critic-step critics, its gradient by central finite differences of
//   that loss (double), the actor's Adam step; α loss and the log α Adam step; Polyak;
// - the head schedule (directly and through Act), evaluation averaging, the switches (the loss
//   ablations model.loss_kl_term / model.loss_var_offset included), thread-count determinism and
//   the divergence error.
#include "agents/pbac.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <numbers>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/checkpoint_file.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "core/settings.h"
#include "kernels/ensemble_mlp.h"
#include "kernels/pbac_loss.h"
#include "kernels/ref/ensemble_mlp_ref.h"
#include "kernels/ref/pbac_loss_ref.h"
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
constexpr uint64_t kSeed = 20240611;

// One update; its typed metrics.
PbacUpdateMetrics UpdateAndReport(Pbac& agent, core::ThreadPool& pool, const SampledBatch& batch,
                                  core::PhaseTimer* timer = nullptr) {
  agent.Update(pool, batch, timer);
  return agent.last_metrics();
}

using PbacCase = test::WithBatch<PbacConfig, 6>;

// The agent of `c` for `num_envs` acting rows and `max_eval_batch` evaluation rows.
AgentDims Dims(const PbacCase& c, int num_envs, int max_eval_batch, uint64_t seed) {
  return test::DimsFor(c, kObs, kAct, num_envs, max_eval_batch, seed);
}

// PBAC-paper with tiny networks; κ large enough that masks have zeros, γ, τ and α off their
// defaults so each one is visible.
PbacCase PaperConfig(int K = 3, int B = 6) {
  PbacCase c;
  c.num_critics = K;
  c.batch_size = B;
  c.bootstrap_rate = 0.3;
  c.gamma = 0.9;
  c.tau = 0.25;
  c.init_alpha = 0.7;
  c.posterior_sampling_rate = 3;
  c.actor_network = {.hidden_dim = 8, .num_layers = 2, .activation = Activation::kCrelu,
                     .layer_norm = true};
  c.critic_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kCrelu,
                      .layer_norm = true};
  return c;
}

// ObjectRL's flags (PBAC-OR), relu without LayerNorm.
PbacCase ObjectRlConfig(int K = 4, int B = 5) {
  PbacCase c = PaperConfig(K, B);
  c.head_resample = HeadResample::kEveryCall;
  c.target_head = TargetHead::kFreshUniform;
  c.actor_loss = ActorLoss::kSingleRandomHeadMinAll;
  c.eval_action = EvalAction::kMeanOfOneSamplePerHead;
  c.actor_network = {.hidden_dim = 12, .num_layers = 3, .activation = Activation::kRelu,
                     .layer_norm = false};
  c.critic_network = {.hidden_dim = 10, .num_layers = 2, .activation = Activation::kRelu,
                      .layer_norm = false};
  return c;
}

SampledBatch MakeBatch(int B, uint64_t salt) { return test::MakeBatch(B, kObs, kAct, salt); }
std::vector<float> RandomObs(int rows, uint64_t salt) { return test::RandomObs(rows, kObs, salt); }

// ---------------------------------------------------------------------------------------------
// An independent double-precision model of the agent's networks.

struct Model {
  PbacConfig c;
  int S = kObs, A = kAct, K = 0;
  bool soft = true;
  kernels::EnsembleMlpShape actor_shape, critic_shape;

  explicit Model(const PbacConfig& config) : c(config), K(config.num_critics) {
    soft = config.actor_kind == ActorKind::kSoft;
    actor_shape = config.actor_network.Shape(1, S, K * (soft ? 2 * A : A));
    critic_shape = config.critic_network.Shape(K, S + A, 1);
  }
  int per_head() const { return soft ? 2 * A : A; }

  // [rows x K·per_head]
  Vec ActorOut(const Vec& params, const Vec& obs, int rows) const {
    Vec out(static_cast<size_t>(rows) * actor_shape.out_dim);
    kernels::ref::EnsembleForward<double>(actor_shape, params.data(), obs.data(),
                                          InputMode::kShared, rows, out.data());
    return out;
  }
  // [K x B]; input [B x (S+A)] shared or [K x B x (S+A)] per member.
  Vec CriticQ(const Vec& params, const Vec& input, InputMode mode, int B) const {
    Vec q(static_cast<size_t>(K) * B);
    kernels::ref::EnsembleForward<double>(critic_shape, params.data(), input.data(), mode, B,
                                          q.data());
    return q;
  }
  // Head h of one actor output row: action a[A] and log π (§1.2a literally; deterministic heads
  // clamp(tanh(o), ±0.9999) and log π = 0). eps may be null (deterministic).
  double SampleHead(const double* row_out, int h, const float* eps, double* a) const {
    if (!soft) {
      for (int j = 0; j < A; ++j) a[j] = std::clamp(std::tanh(row_out[h * A + j]), -0.9999, 0.9999);
      return 0.0;
    }
    return test::SquashedSample(row_out + h * 2 * A, A, eps, a);
  }
  Vec HeadMean(const double* row_out, int h) const {
    Vec a(A);
    for (int j = 0; j < A; ++j) {
      const double o = row_out[h * per_head() + j];
      a[j] = soft ? std::tanh(o) : std::clamp(std::tanh(o), -0.9999, 0.9999);
    }
    return a;
  }
};

// Everything an update reads, copied before it runs.
struct Snapshot {
  Vec critic, target, actor;
  Vec critic_m, critic_v, actor_m, actor_v;
  int64_t critic_step = 0, actor_step = 0;
  double log_alpha = 0;
  int active_head0 = 0;
};

Snapshot Take(Pbac& agent) {
  Snapshot s;
  s.critic = ToDouble(agent.critics().params());
  s.target = ToDouble(agent.critics().target_params());
  s.actor = ToDouble(agent.actor().params());
  s.critic_m = ToDouble(agent.critics().adam_state().m);
  s.critic_v = ToDouble(agent.critics().adam_state().v);
  s.critic_step = agent.critics().adam_state().step;
  s.actor_m = ToDouble(agent.actor().adam_state().m);
  s.actor_v = ToDouble(agent.actor().adam_state().v);
  s.actor_step = agent.actor().adam_state().step;
  s.log_alpha = agent.log_alpha()[0];
  s.active_head0 = agent.head_schedule().active_head(0);
  return s;
}

// Bellman targets y [K x B] (§2.4) from head `head` with the target noise of update t.
// done_on_truncated: the wrong reading (truncation stops bootstrapping), for contrast.
Vec RefTargets(const Model& md, const Snapshot& s, const SampledBatch& batch, int head, int64_t t,
               uint64_t seed, bool done_on_truncated = false) {
  const int B = static_cast<int>(batch.batch_size), K = md.K, A = md.A;
  std::vector<float> eps(static_cast<size_t>(B) * A, 0.0f);
  if (md.soft) {
    kernels::FillStandardNormal({seed, StreamPurpose::kTargetNoise, 0}, static_cast<uint64_t>(t),
                                B, A, eps);
  }
  const Vec out = md.ActorOut(s.actor, ToDouble(batch.next_obs), B);
  Vec next_a(static_cast<size_t>(B) * A), log_pi(B);
  for (int b = 0; b < B; ++b) {
    log_pi[b] = md.SampleHead(&out[static_cast<size_t>(b) * md.actor_shape.out_dim], head,
                              &eps[static_cast<size_t>(b) * A], &next_a[static_cast<size_t>(b) * A]);
  }
  const Vec x = ConcatInput(batch.next_obs.data(), next_a, B, 1, md.S, A);
  const Vec q_next = md.CriticQ(s.target, x, InputMode::kShared, B);
  const double alpha = md.soft ? std::exp(s.log_alpha) : 0.0;
  Vec y(static_cast<size_t>(K) * B);
  for (int k = 0; k < K; ++k) {
    for (int b = 0; b < B; ++b) {
      const bool done = batch.terminated[b] != 0 || (done_on_truncated && batch.truncated[b] != 0);
      const double soft_q = q_next[static_cast<size_t>(k) * B + b] - alpha * log_pi[b];
      y[static_cast<size_t>(k) * B + b] =
          double{batch.reward[b]} + md.c.gamma * (done ? 0.0 : 1.0) * soft_q;
    }
  }
  return y;
}

// The loss constants and switches of `c`, as the agent gives them to the loss kernel.
kernels::PbacLossConfig LossConfigOf(const PbacConfig& c) {
  return {.gamma = c.gamma,
          .prior_variance = c.prior_variance,
          .variance_clamp = c.variance_clamp,
          .kl_term = c.loss_kl_term,
          .var_offset = c.loss_var_offset};
}

struct RefCritic {
  Vec q, y, dq, grad;
  std::vector<uint8_t> mask;
  kernels::PbacLossTerms terms;
};

RefCritic RefCriticLoss(const Model& md, const Snapshot& s, const SampledBatch& batch,
                        const Vec& y, int64_t t, uint64_t seed) {
  const int B = static_cast<int>(batch.batch_size), K = md.K;
  RefCritic r;
  r.y = y;
  const Vec x = ConcatInput(batch.obs.data(), ToDouble(batch.action), B, 1, md.S, md.A);
  r.q = md.CriticQ(s.critic, x, InputMode::kShared, B);
  r.mask.resize(static_cast<size_t>(K) * B);
  kernels::ref::DrawBootstrapMask({{seed, StreamPurpose::kBootstrapMask, 0},
                                   static_cast<uint64_t>(t), md.c.bootstrap_rate},
                                  K, B, r.mask);
  r.dq.resize(r.q.size());
  r.terms = kernels::ref::PbacLoss(r.q, r.y, r.mask, K, B, LossConfigOf(md.c), r.dq);
  r.grad.resize(s.critic.size());
  kernels::ref::EnsembleBackward<double>(md.critic_shape, s.critic.data(), x.data(),
                                         InputMode::kShared, B, r.dq.data(), r.grad.data(), {},
                                         nullptr);
  return r;
}

struct RefActor {
  double loss = 0;
  Vec log_pi_selected;
};

// §2.5: per-head-own-critic (objectrl_head < 0) or one head against the min of all critics.
RefActor RefActorLoss(const Model& md, const Vec& actor, const Vec& critic,
                      const SampledBatch& batch, const std::vector<float>& eps_all, double alpha,
                      int objectrl_head) {
  const int B = static_cast<int>(batch.batch_size), K = md.K, A = md.A;
  const Vec out = md.ActorOut(actor, ToDouble(batch.obs), B);
  // a [K x B x A] (critic-major), log π [K x B].
  Vec a(static_cast<size_t>(K) * B * A), lp(static_cast<size_t>(K) * B);
  for (int b = 0; b < B; ++b) {
    for (int k = 0; k < K; ++k) {
      lp[static_cast<size_t>(k) * B + b] =
          md.SampleHead(&out[static_cast<size_t>(b) * md.actor_shape.out_dim], k,
                        md.soft ? &eps_all[(static_cast<size_t>(b) * K + k) * A] : nullptr,
                        &a[(static_cast<size_t>(k) * B + b) * A]);
    }
  }
  RefActor r;
  if (objectrl_head < 0) {
    const Vec x = ConcatInput(batch.obs.data(), a, B, K, md.S, A);
    const Vec q = md.CriticQ(critic, x, InputMode::kPerMember, B);
    for (size_t i = 0; i < q.size(); ++i) r.loss += alpha * lp[i] - q[i];
    r.loss /= static_cast<double>(K) * B;
    r.log_pi_selected = lp;
  } else {
    const int j = objectrl_head;
    const Vec aj(a.begin() + static_cast<ptrdiff_t>(j) * B * A,
                 a.begin() + static_cast<ptrdiff_t>(j + 1) * B * A);
    const Vec x = ConcatInput(batch.obs.data(), aj, B, 1, md.S, A);
    const Vec q = md.CriticQ(critic, x, InputMode::kShared, B);
    for (int b = 0; b < B; ++b) {
      double qmin = q[b];
      for (int k = 1; k < K; ++k) qmin = std::min(qmin, q[static_cast<size_t>(k) * B + b]);
      const double lpj = lp[static_cast<size_t>(j) * B + b];
      r.loss += alpha * lpj - qmin;
      r.log_pi_selected.push_back(lpj);
    }
    r.loss /= B;
  }
  return r;
}

// The test's model of everything random that lives across updates.
struct CrossUpdateModel {
  explicit CrossUpdateModel(uint64_t seed) : target_head_rng(seed, StreamPurpose::kTargetHead, 0) {}
  core::RngStream target_head_rng;
  double alpha_m = 0, alpha_v = 0;
  int64_t alpha_step = 0;
};

// Runs agent.Update on `batch` and checks every piece of it against the reference.
void CheckedUpdate(Pbac& agent, core::ThreadPool& pool, const SampledBatch& batch,
                                CrossUpdateModel& model, uint64_t seed) {
  const Model md(agent.config());
  const PbacConfig& c = agent.config();
  const int B = static_cast<int>(batch.batch_size), K = md.K, A = md.A;
  const Snapshot s = Take(agent);
  const int64_t t = agent.num_updates();
  SCOPED_TRACE("update " + std::to_string(t));

  // Head draws of this update from (seed, kTargetHead, 0): the target's first, then the actor's.
  const int target_head = c.target_head == TargetHead::kActive
                              ? s.active_head0
                              : static_cast<int>(model.target_head_rng.UniformInt(K));
  const int actor_head = c.actor_loss == ActorLoss::kSingleRandomHeadMinAll
                             ? static_cast<int>(model.target_head_rng.UniformInt(K))
                             : -1;
  const Vec y = RefTargets(md, s, batch, target_head, t, seed);
  const RefCritic rc = RefCriticLoss(md, s, batch, y, t, seed);
  Vec critic_after = s.critic, cm = s.critic_m, cv = s.critic_v;
  AdamDouble({.lr = c.critic_lr}, s.critic_step + 1, critic_after, cm, cv, rc.grad);

  const PbacUpdateMetrics m = UpdateAndReport(agent, pool, batch);
  EXPECT_EQ(agent.num_updates(), t + 1);

  // (1) target and critic loss.
  double y_mean = 0, q_mean = 0;
  for (double v : y) y_mean += v;
  for (double v : rc.q) q_mean += v;
  y_mean /= static_cast<double>(K) * B;
  q_mean /= static_cast<double>(K) * B;
  EXPECT_NEAR(m.target_mean, y_mean, 1e-5 * std::max(1.0, std::abs(y_mean)));
  EXPECT_NEAR(m.q_mean, q_mean, 1e-5 * std::max(1.0, std::abs(q_mean)));
  const double tol_loss = 2e-5 * std::max(1.0, std::abs(rc.terms.loss));
  EXPECT_NEAR(m.critic_loss, rc.terms.loss, tol_loss);
  EXPECT_NEAR(m.emp, rc.terms.emp, tol_loss);
  EXPECT_NEAR(m.kl_term, rc.terms.kl_term, tol_loss);
  EXPECT_NEAR(m.var_offset, rc.terms.var_offset, tol_loss);
  EXPECT_EQ(m.variance_clamped, rc.terms.num_clamped);

  // (2) critic gradient and Adam step.
  ExpectClose(agent.critics().grads(), rc.grad, 2e-5 * MaxAbs(rc.grad), 1e-4, "critic grad");
  EXPECT_EQ(agent.critics().adam_state().step, s.critic_step + 1);
  ExpectClose(agent.critics().params(), critic_after, 1e-7, 1e-5, "critic params after Adam");

  // (3) actor loss from the updated critics, its gradient, the actor's Adam step.
  const Vec critic_post = ToDouble(agent.critics().params());
  std::vector<float> eps_all(static_cast<size_t>(B) * K * A, 0.0f);
  if (md.soft) {
    kernels::FillStandardNormal({seed, StreamPurpose::kActorNoise, 0}, static_cast<uint64_t>(t),
                                B, int64_t{K} * A, eps_all);
  }
  const double alpha = md.soft ? std::exp(s.log_alpha) : 0.0;
  const RefActor ra = RefActorLoss(md, s.actor, critic_post, batch, eps_all, alpha, actor_head);
  EXPECT_NEAR(m.actor_loss, ra.loss, 2e-5 * std::max(1.0, std::abs(ra.loss)));
  double lp_mean = 0;
  for (double v : ra.log_pi_selected) lp_mean += v;
  lp_mean /= static_cast<double>(ra.log_pi_selected.size());
  EXPECT_NEAR(m.log_pi_mean, lp_mean, 1e-5 * std::max(1.0, std::abs(lp_mean)));

  const Vec g_fd = CentralDifferences(
      [&](const Vec& theta) {
        return RefActorLoss(md, theta, critic_post, batch, eps_all, alpha, actor_head).loss;
      },
      s.actor, 1e-6);
  ASSERT_GT(MaxAbs(g_fd), 1e-3);
  // The agent's gradient, recovered from its first moment: m_t = β1 m_{t−1} + (1 − β1) g.
  const std::span<const float> m_new = agent.actor().adam_state().m;
  Vec g_agent(g_fd.size());
  for (size_t i = 0; i < g_agent.size(); ++i) {
    g_agent[i] = (double{m_new[i]} - double{0.9f} * s.actor_m[i]) / double{0.1f};
  }
  ExpectClose(g_agent, g_fd, 1e-4 * MaxAbs(g_fd), 1e-3, "actor grad vs finite differences");
  Vec actor_after = s.actor, am = s.actor_m, av = s.actor_v;
  AdamDouble({.lr = c.actor_lr}, s.actor_step + 1, actor_after, am, av, g_fd);
  ExpectClose(agent.actor().params(), actor_after, 1e-7, 1e-5, "actor params after Adam");

  // (4) α loss over the actor-loss log-probs, one Adam step on log α.
  if (md.soft && c.learn_alpha) {
    const double h_bar = c.target_entropy.value_or(-static_cast<double>(A));
    double loss = 0;
    for (double lp : ra.log_pi_selected) loss += -alpha * (lp + h_bar);
    loss /= static_cast<double>(ra.log_pi_selected.size());
    EXPECT_NEAR(m.alpha_loss, loss, 1e-5 * std::max(1.0, std::abs(loss)));
    Vec p{s.log_alpha}, mm{model.alpha_m}, vv{model.alpha_v};
    AdamDouble({.lr = c.alpha_lr}, ++model.alpha_step, p, mm, vv, {loss});
    model.alpha_m = mm[0];
    model.alpha_v = vv[0];
    EXPECT_NEAR(agent.log_alpha()[0], p[0], 1e-7);
    EXPECT_NE(agent.log_alpha()[0], static_cast<float>(s.log_alpha));
  } else {
    EXPECT_EQ(m.alpha_loss, 0.0);
    EXPECT_EQ(agent.log_alpha()[0], static_cast<float>(s.log_alpha));
  }
  EXPECT_DOUBLE_EQ(m.alpha, agent.alpha());
  if (!md.soft) {
    EXPECT_EQ(m.alpha, 0.0);
  }

  // (5) Polyak: target ← (1 − τ) target + τ online_after.
  Vec target_after(s.target.size());
  for (size_t i = 0; i < target_after.size(); ++i) {
    target_after[i] = (1 - c.tau) * s.target[i] + c.tau * critic_post[i];
  }
  ExpectClose(agent.critics().target_params(), target_after, 1e-7, 1e-6, "target after Polyak");
}

void ActAll(Pbac& agent, core::ThreadPool& pool, int num_envs, uint64_t salt,
            std::vector<uint8_t> starts) {
  const std::vector<float> obs = RandomObs(num_envs, salt);
  std::vector<float> actions(static_cast<size_t>(num_envs) * kAct);
  agent.Act(pool, {obs.data(), num_envs, kObs}, starts, {actions.data(), num_envs, kAct});
}

// Three checked updates with acting in between (the active head moves).
void RunCheckedUpdates(const PbacCase& config, uint64_t seed) {
  core::ThreadPool pool(1);
  Pbac agent(config, Dims(config, /*num_envs=*/2, /*max_eval_batch=*/3, seed));
  CrossUpdateModel model(seed);
  for (int u = 0; u < 3; ++u) {
    for (int i = 0; i < 2; ++i) ActAll(agent, pool, 2, 100 + u * 10 + i, {uint8_t(u == 0), 0});
    const SampledBatch batch = MakeBatch(config.batch_size, 500 + u);
    CheckedUpdate(agent, pool, batch, model, seed);
    if (::testing::Test::HasFatalFailure()) return;
  }
}

// ---------------------------------------------------------------------------------------------
// 1-4: the update's math.

TEST(PbacUpdate, PaperVariantMatchesReference) { RunCheckedUpdates(PaperConfig(), kSeed); }

TEST(PbacUpdate, PaperVariantFourCriticsLargerBatch) {
  PbacCase c = PaperConfig(4, 8);
  c.actor_network = {.hidden_dim = 10, .num_layers = 3, .activation = Activation::kRelu,
                     .layer_norm = true};
  c.critic_network = {.hidden_dim = 12, .num_layers = 2, .activation = Activation::kCrelu,
                      .layer_norm = false};
  c.target_entropy = -0.5;
  RunCheckedUpdates(c, kSeed + 1);
}

TEST(PbacUpdate, ObjectRlVariantMatchesReference) { RunCheckedUpdates(ObjectRlConfig(), kSeed); }

TEST(PbacUpdate, SingleRandomHeadWithActiveTargetHead) {
  // kActive target: the first kTargetHead draw of an update is the actor's head.
  PbacCase c = ObjectRlConfig(3, 6);
  c.target_head = TargetHead::kActive;
  c.head_resample = HeadResample::kPsrAndEpisode;
  RunCheckedUpdates(c, kSeed + 2);
}

TEST(PbacUpdate, PerHeadLossWithFreshTargetHead) {
  PbacCase c = PaperConfig(4, 5);
  c.target_head = TargetHead::kFreshUniform;
  RunCheckedUpdates(c, kSeed + 3);
}

TEST(PbacUpdate, FixedAlphaMatchesReference) {
  PbacCase c = PaperConfig();
  c.learn_alpha = false;
  RunCheckedUpdates(c, kSeed + 4);
}

TEST(PbacUpdate, DeterministicActorMatchesReference) {
  PbacCase c = PaperConfig(2, 6);  // PBAC-det: K = 2, independent targets
  c.actor_kind = ActorKind::kDeterministic;
  c.target_init = TargetInit::kIndependent;
  RunCheckedUpdates(c, kSeed + 5);
}

TEST(PbacUpdate, LossAblationsMatchReference) {
  // model.loss_kl_term / model.loss_var_offset reach the loss and its gradient: the checked
  // critic loss, gradient and Adam step are the reference's with the same terms dropped.
  for (const auto& [kl_term, var_offset] :
       {std::pair{false, true}, {true, false}, {false, false}}) {
    SCOPED_TRACE(testing::Message() << "loss_kl_term=" << kl_term << " loss_var_offset="
                                    << var_offset);
    PbacCase c = PaperConfig();
    c.loss_kl_term = kl_term;
    c.loss_var_offset = var_offset;
    RunCheckedUpdates(c, kSeed + 6);
  }
}

TEST(PbacUpdate, DeterministicActorHasNoAlphaAndNoEntropy) {
  PbacCase c = PaperConfig();
  c.actor_kind = ActorKind::kDeterministic;
  core::ThreadPool pool(1);
  Pbac a(c, Dims(c, 1, 1, kSeed));
  c.init_alpha = 3.0;  // would change the target and the actor loss if α entered anywhere
  Pbac b(c, Dims(c, 1, 1, kSeed));
  EXPECT_EQ(a.alpha(), 0.0);
  for (int u = 0; u < 2; ++u) {
    const SampledBatch batch = MakeBatch(c.batch_size, 600 + u);
    const PbacUpdateMetrics ma = UpdateAndReport(a, pool, batch);
    const PbacUpdateMetrics mb = UpdateAndReport(b, pool, batch);
    EXPECT_EQ(ma.alpha, 0.0);
    EXPECT_EQ(ma.alpha_loss, 0.0);
    EXPECT_EQ(ma.log_pi_mean, 0.0);
    EXPECT_EQ(ma.critic_loss, mb.critic_loss);
    EXPECT_EQ(ma.actor_loss, mb.actor_loss);
  }
  EXPECT_TRUE(SameBytes(a.critics().params(), b.critics().params()));
  EXPECT_TRUE(SameBytes(a.actor().params(), b.actor().params()));
  EXPECT_EQ(a.alpha(), 0.0);
}

TEST(PbacUpdate, OnlyTerminatedStopsBootstrapping) {
  const PbacCase c = PaperConfig();
  const Model md(c);
  core::ThreadPool pool(1);
  const SampledBatch batch = MakeBatch(c.batch_size, 700);
  Pbac agent(c, Dims(c, 1, 1, kSeed));
  ActAll(agent, pool, 1, 1, {1});
  const Snapshot s = Take(agent);
  const PbacUpdateMetrics m = UpdateAndReport(agent, pool, batch);

  // Terminated rows target exactly r (γ(1−d) multiplies the Q and the entropy part).
  const Vec y = RefTargets(md, s, batch, s.active_head0, 0, kSeed);
  for (int k = 0; k < c.num_critics; ++k) {
    EXPECT_EQ(y[static_cast<size_t>(k) * c.batch_size + 1], double{batch.reward[1]});
    EXPECT_NE(y[static_cast<size_t>(k) * c.batch_size + 2], double{batch.reward[2]});
  }
  const RefCritic right = RefCriticLoss(md, s, batch, y, 0, kSeed);
  const RefCritic wrong =
      RefCriticLoss(md, s, batch, RefTargets(md, s, batch, s.active_head0, 0, kSeed, true), 0, kSeed);
  EXPECT_NEAR(m.critic_loss, right.terms.loss, 2e-5);
  EXPECT_GT(std::abs(m.critic_loss - wrong.terms.loss), 1e-3);

  // Flipping truncated changes nothing at all; flipping terminated changes the critic step.
  SampledBatch flipped_trunc = batch, flipped_term = batch;
  for (int b = 0; b < c.batch_size; ++b) {
    flipped_trunc.truncated[b] = flipped_trunc.truncated[b] ? 0 : 1;
  }
  flipped_term.terminated[0] = 1;
  Pbac a1(c, Dims(c, 1, 1, kSeed)), a2(c, Dims(c, 1, 1, kSeed)), a3(c, Dims(c, 1, 1, kSeed));
  for (Pbac* a : {&a1, &a2, &a3}) ActAll(*a, pool, 1, 1, {1});
  const PbacUpdateMetrics m1 = UpdateAndReport(a1, pool, batch);
  const PbacUpdateMetrics m2 = UpdateAndReport(a2, pool, flipped_trunc);
  const PbacUpdateMetrics m3 = UpdateAndReport(a3, pool, flipped_term);
  EXPECT_EQ(m1.critic_loss, m.critic_loss);
  EXPECT_EQ(m1.critic_loss, m2.critic_loss);
  EXPECT_EQ(m1.target_mean, m2.target_mean);
  EXPECT_TRUE(SameBytes(a1.critics().params(), a2.critics().params()));
  EXPECT_TRUE(SameBytes(a1.actor().params(), a2.actor().params()));
  EXPECT_NE(m1.target_mean, m3.target_mean);
  EXPECT_FALSE(SameBytes(a1.critics().params(), a3.critics().params()));
}

TEST(PbacUpdate, MaskHasZerosAndMatters) {
  // The test batches exercise the mask: κ = 0.3 masks some entries of update 0, and with the
  // all-ones mask the loss would differ.
  const PbacCase c = PaperConfig();
  const Model md(c);
  core::ThreadPool pool(1);
  Pbac agent(c, Dims(c, 1, 1, kSeed));
  const SampledBatch batch = MakeBatch(c.batch_size, 701);
  const Snapshot s = Take(agent);
  const PbacUpdateMetrics m = UpdateAndReport(agent, pool, batch);
  const Vec y = RefTargets(md, s, batch, s.active_head0, 0, kSeed);
  RefCritic r = RefCriticLoss(md, s, batch, y, 0, kSeed);
  int zeros = 0;
  for (uint8_t v : r.mask) zeros += v == 0;
  EXPECT_GT(zeros, 0);
  EXPECT_LT(zeros, static_cast<int>(r.mask.size()));
  std::vector<uint8_t> ones(r.mask.size(), 1);
  Vec dq(r.q.size());
  const kernels::PbacLossTerms all =
      kernels::ref::PbacLoss(r.q, y, ones, c.num_critics, c.batch_size, LossConfigOf(c), dq);
  EXPECT_NEAR(m.critic_loss, r.terms.loss, 2e-5);
  EXPECT_GT(std::abs(m.critic_loss - all.loss), 1e-3);
}

// ---------------------------------------------------------------------------------------------
// 5: head schedule.

// The schedule as §2.6 states it, with its own stream per env.
struct ScheduleModel {
  ScheduleModel(int k, int rate, HeadResample resample, int envs, uint64_t seed,
                bool reset_e = false)
      : K(k), psr(rate), mode(resample), reset_e_at_episode(reset_e) {
    for (int i = 0; i < envs; ++i) rngs.emplace_back(seed, StreamPurpose::kHeadSchedule, i);
    e.assign(envs, 0);
    head.assign(envs, 0);
  }
  int Next(int env, bool start) {
    if (reset_e_at_episode && start) e[env] = 0;
    if (mode == HeadResample::kEveryCall || start || e[env] % psr == 0) {
      head[env] = static_cast<int>(rngs[env].UniformInt(K));
    }
    ++e[env];
    return head[env];
  }
  int K, psr;
  HeadResample mode;
  bool reset_e_at_episode;
  std::vector<core::RngStream> rngs;
  std::vector<int64_t> e;
  std::vector<int> head;
};

// Episode starts of env 0 and env 1 over 24 steps (mid-period starts, so a counter reset at
// episode boundaries would shift the resample times).
bool Start(int env, int step) {
  static const std::vector<int> s0 = {0, 4, 5, 13, 20};
  static const std::vector<int> s1 = {0, 7, 8, 16};
  const auto& s = env == 0 ? s0 : s1;
  return std::find(s.begin(), s.end(), step) != s.end();
}

TEST(PbacHeadSchedule, ResamplesAtEpisodeStartAndEveryPsrStepsPerEnv) {
  constexpr int K = 4, kPsr = 3, kSteps = 24;
  HeadSchedule schedule(K, kPsr, HeadResample::kPsrAndEpisode, 2, kSeed);
  ScheduleModel model(K, kPsr, HeadResample::kPsrAndEpisode, 2, kSeed);
  ScheduleModel wrong(K, kPsr, HeadResample::kPsrAndEpisode, 2, kSeed, /*reset_e=*/true);
  std::vector<int> got0, wrong0;
  // Interleave unevenly: env 0 takes steps in pairs, env 1 one at a time.
  int step0 = 0, step1 = 0;
  while (step0 < kSteps || step1 < kSteps) {
    for (int r = 0; r < 2 && step0 < kSteps; ++r, ++step0) {
      const int h = schedule.Next(0, Start(0, step0));
      EXPECT_EQ(h, model.Next(0, Start(0, step0))) << "env 0 step " << step0;
      EXPECT_EQ(schedule.active_head(0), h);
      got0.push_back(h);
      wrong0.push_back(wrong.Next(0, Start(0, step0)));
    }
    if (step1 < kSteps) {
      EXPECT_EQ(schedule.Next(1, Start(1, step1)), model.Next(1, Start(1, step1)))
          << "env 1 step " << step1;
      ++step1;
    }
  }
  EXPECT_EQ(schedule.interactions(0), kSteps);
  EXPECT_EQ(schedule.interactions(1), kSteps);
  EXPECT_NE(got0, wrong0);  // the test can tell "e not reset at episodes" from the alternative

  // Env 1's heads do not depend on env 0's calls: env 1 alone gives the same sequence.
  HeadSchedule alone(K, kPsr, HeadResample::kPsrAndEpisode, 2, kSeed);
  ScheduleModel model1(K, kPsr, HeadResample::kPsrAndEpisode, 2, kSeed);
  for (int st = 0; st < kSteps; ++st) {
    EXPECT_EQ(alone.Next(1, Start(1, st)), model1.Next(1, Start(1, st)));
  }
  EXPECT_EQ(alone.interactions(0), 0);
}

TEST(PbacHeadSchedule, HoldsTheHeadBetweenResamples) {
  // Explicit: with no episode starts after the first, the head is constant on [3n, 3n + 3).
  HeadSchedule schedule(1000, 3, HeadResample::kPsrAndEpisode, 1, kSeed);
  std::vector<int> heads;
  for (int st = 0; st < 12; ++st) heads.push_back(schedule.Next(0, st == 0));
  for (int st = 0; st < 12; ++st) EXPECT_EQ(heads[st], heads[st - st % 3]) << st;
  EXPECT_NE(heads[0], heads[3]);  // K = 1000: a repeat draw would be a 1e-3 coincidence
  // An episode start at step 13 resamples; the next scheduled resample stays at 15.
  const int h12 = schedule.Next(0, false);
  const int h13 = schedule.Next(0, true);
  const int h14 = schedule.Next(0, false);
  const int h15 = schedule.Next(0, false);
  EXPECT_NE(h12, heads[11]);  // step 12 is a multiple of 3: a fresh draw
  EXPECT_NE(h13, h12);
  EXPECT_EQ(h14, h13);
  EXPECT_NE(h15, h14);
}

TEST(PbacHeadSchedule, EveryCallDrawsFromTheEnvsOwnStream) {
  constexpr int K = 5;
  HeadSchedule schedule(K, 5, HeadResample::kEveryCall, 3, kSeed);
  std::vector<core::RngStream> rngs;
  for (int i = 0; i < 3; ++i) rngs.emplace_back(kSeed, StreamPurpose::kHeadSchedule, i);
  for (int st = 0; st < 20; ++st) {
    for (int env : {2, 0, 1}) {
      if (env == 1 && st % 2 == 1) continue;  // env 1 steps half as often
      EXPECT_EQ(schedule.Next(env, st == 0), static_cast<int>(rngs[env].UniformInt(K)))
          << "env " << env << " step " << st;
    }
  }
}

// Act: each env acts with its own schedule's head and its own noise stream (seed,
// kPolicyNoise, env).
void CheckActThroughAgent(const PbacCase& c) {
  constexpr int kEnvs = 3;
  const Model md(c);
  core::ThreadPool pool(1);
  Pbac agent(c, Dims(c, kEnvs, 2, kSeed));
  ScheduleModel schedule(c.num_critics, c.posterior_sampling_rate, c.head_resample, kEnvs, kSeed);
  std::vector<core::RngStream> noise;
  for (int i = 0; i < kEnvs; ++i) noise.emplace_back(kSeed, StreamPurpose::kPolicyNoise, i);
  const Vec actor = ToDouble(agent.actor().params());
  for (int st = 0; st < 10; ++st) {
    const std::vector<float> obs = RandomObs(kEnvs, 900 + st);
    std::vector<uint8_t> starts(kEnvs);
    for (int i = 0; i < kEnvs; ++i) starts[i] = (st == 0 || (i == 1 && st == 4)) ? 1 : 0;
    std::vector<float> actions(static_cast<size_t>(kEnvs) * kAct);
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    const Vec out = md.ActorOut(actor, ToDouble(obs), kEnvs);
    for (int i = 0; i < kEnvs; ++i) {
      const int h = schedule.Next(i, starts[i] != 0);
      EXPECT_EQ(agent.head_schedule().active_head(i), h) << "env " << i << " step " << st;
      std::vector<float> eps(kAct, 0.0f);
      if (md.soft) {
        for (float& e : eps) e = static_cast<float>(noise[i].Normal());
      }
      Vec a(kAct);
      md.SampleHead(&out[static_cast<size_t>(i) * md.actor_shape.out_dim], h, eps.data(), a.data());
      for (int j = 0; j < kAct; ++j) {
        EXPECT_NEAR(actions[i * kAct + j], a[j], 1e-5) << "env " << i << " step " << st;
      }
    }
  }
  for (int i = 0; i < kEnvs; ++i) EXPECT_EQ(agent.head_schedule().interactions(i), 10);
}

TEST(PbacHeadSchedule, ActUsesEachEnvsHeadAndNoise) {
  PbacCase c = PaperConfig(4, 6);
  CheckActThroughAgent(c);
  c.head_resample = HeadResample::kEveryCall;
  CheckActThroughAgent(c);
  c.actor_kind = ActorKind::kDeterministic;
  c.head_resample = HeadResample::kPsrAndEpisode;
  CheckActThroughAgent(c);
}

// ---------------------------------------------------------------------------------------------
// 6: evaluation averaging.

// ActEval on `rows` rows, twice (the second call checks the noise streams move on).
void CheckEval(const PbacCase& c, bool scale_up_last_layer) {
  const Model md(c);
  constexpr int kRows = 3;
  const int K = md.K, A = md.A;
  core::ThreadPool pool(1);
  Pbac agent(c, Dims(c, 1, /*max_eval_batch=*/4, kSeed));
  if (scale_up_last_layer) {
    // Large pre-tanh outputs: the deterministic ±0.9999 clamp becomes active.
    const int last = md.actor_shape.num_layers - 1;
    const int64_t begin = md.actor_shape.WeightOffset(last, 0);
    for (int64_t i = begin; i < md.actor_shape.NumParams(); ++i) agent.actor().params()[i] *= 40.0f;
  }
  const Vec actor = ToDouble(agent.actor().params());
  std::vector<core::RngStream> noise;
  for (int r = 0; r < kRows; ++r) noise.emplace_back(kSeed, StreamPurpose::kEvalNoise, r);
  const bool sampled = md.soft && c.eval_action != EvalAction::kMeanOfHeadMeans;
  const int samples = c.eval_action == EvalAction::kMeanOfHeadEvalActions ? 100 : 1;
  int clamped = 0;
  for (int call = 0; call < 2; ++call) {
    const std::vector<float> obs = RandomObs(kRows, 950 + call);
    std::vector<float> actions(kRows * kAct);
    agent.ActEval(pool, {obs.data(), kRows, kObs}, {actions.data(), kRows, kAct});
    const Vec out = md.ActorOut(actor, ToDouble(obs), kRows);
    for (int r = 0; r < kRows; ++r) {
      const double* row = &out[static_cast<size_t>(r) * md.actor_shape.out_dim];
      Vec sum(A, 0.0);
      for (int s = 0; s < (sampled ? samples : 1); ++s) {
        std::vector<float> eps(static_cast<size_t>(K) * A);
        if (sampled) {
          for (float& e : eps) e = static_cast<float>(noise[r].Normal());
        }
        for (int h = 0; h < K; ++h) {
          Vec a(A);
          if (sampled) {
            md.SampleHead(row, h, &eps[static_cast<size_t>(h) * A], a.data());
          } else {
            a = md.HeadMean(row, h);
          }
          for (int j = 0; j < A; ++j) {
            sum[j] += a[j];
            clamped += std::abs(a[j]) == 0.9999;
          }
        }
      }
      for (int j = 0; j < A; ++j) {
        EXPECT_NEAR(actions[r * A + j], sum[j] / (K * (sampled ? samples : 1)), 2e-6)
            << "call " << call << " row " << r << " dim " << j;
      }
    }
  }
  if (scale_up_last_layer) {
    EXPECT_GT(clamped, 0);
  }
}

TEST(PbacEval, MeanOfHeadMeans) {
  PbacCase c = PaperConfig(4, 6);
  c.eval_action = EvalAction::kMeanOfHeadMeans;
  CheckEval(c, false);
}

TEST(PbacEval, MeanOfOneSamplePerHead) {
  PbacCase c = PaperConfig(4, 6);
  c.eval_action = EvalAction::kMeanOfOneSamplePerHead;
  CheckEval(c, false);
}

TEST(PbacEval, MeanOfHeadEvalActions) {
  PbacCase c = PaperConfig(3, 6);
  c.eval_action = EvalAction::kMeanOfHeadEvalActions;
  CheckEval(c, false);
}

TEST(PbacEval, DeterministicHeadsAreClampedAndNeverSampled) {
  PbacCase c = PaperConfig(3, 6);
  c.actor_kind = ActorKind::kDeterministic;
  for (EvalAction e : {EvalAction::kMeanOfHeadMeans, EvalAction::kMeanOfOneSamplePerHead,
                       EvalAction::kMeanOfHeadEvalActions}) {
    c.eval_action = e;
    CheckEval(c, true);
  }
}

TEST(PbacEval, EvaluationDoesNotPerturbTraining) {
  const PbacCase c = PaperConfig();
  PbacCase c2 = c;
  c2.eval_action = EvalAction::kMeanOfOneSamplePerHead;
  core::ThreadPool pool(1);
  Pbac a(c, Dims(c, 1, 3, kSeed)), b(c2, Dims(c2, 1, 3, kSeed));
  const std::vector<float> obs = RandomObs(3, 77);
  std::vector<float> act(3 * kAct);
  for (int u = 0; u < 3; ++u) {
    b.ActEval(pool, {obs.data(), 3, kObs}, {act.data(), 3, kAct});
    const SampledBatch batch = MakeBatch(c.batch_size, 800 + u);
    a.Update(pool, batch);
    b.Update(pool, batch);
  }
  EXPECT_TRUE(SameBytes(a.critics().params(), b.critics().params()));
  EXPECT_TRUE(SameBytes(a.actor().params(), b.actor().params()));
  EXPECT_EQ(a.log_alpha()[0], b.log_alpha()[0]);
}

// ---------------------------------------------------------------------------------------------
// 7: switches change what they should and nothing else.

TEST(PbacSwitches, TargetInit) {
  PbacCase c = PaperConfig();
  Pbac copy(c, Dims(c, 1, 1, kSeed));
  c.target_init = TargetInit::kIndependent;
  Pbac independent(c, Dims(c, 1, 1, kSeed));
  EXPECT_TRUE(SameBytes(copy.critics().params(), copy.critics().target_params()));
  EXPECT_TRUE(SameBytes(copy.critics().params(), independent.critics().params()));
  EXPECT_TRUE(SameBytes(copy.actor().params(), independent.actor().params()));
  const auto online = independent.critics().params();
  const auto target = independent.critics().target_params();
  size_t differ = 0;
  for (size_t i = 0; i < online.size(); ++i) differ += online[i] != target[i];
  EXPECT_GT(differ, online.size() * 9 / 10);
}

TEST(PbacSwitches, PolyakWithTauOneCopiesOnline) {
  PbacCase c = PaperConfig();
  c.tau = 1.0;
  c.target_init = TargetInit::kIndependent;
  core::ThreadPool pool(1);
  Pbac agent(c, Dims(c, 1, 1, kSeed));
  agent.Update(pool, MakeBatch(c.batch_size, 10));
  EXPECT_TRUE(SameBytes(agent.critics().params(), agent.critics().target_params()));
}

TEST(PbacSwitches, ActorLossAndLearnAlphaLeaveTheCriticStepAlone) {
  // Update 1: the critic step precedes the actor and α steps, so these switches change only
  // the actor (resp. α).
  const PbacCase base = PaperConfig();
  PbacCase objectrl = base, fixed_alpha = base;
  objectrl.actor_loss = ActorLoss::kSingleRandomHeadMinAll;
  fixed_alpha.learn_alpha = false;
  core::ThreadPool pool(1);
  Pbac a(base, Dims(base, 1, 1, kSeed)), b(objectrl, Dims(objectrl, 1, 1, kSeed)),
      d(fixed_alpha, Dims(fixed_alpha, 1, 1, kSeed));
  const SampledBatch batch = MakeBatch(base.batch_size, 11);
  const PbacUpdateMetrics ma = UpdateAndReport(a, pool, batch), mb = UpdateAndReport(b, pool, batch),
                          md = UpdateAndReport(d, pool, batch);
  EXPECT_EQ(ma.critic_loss, mb.critic_loss);
  EXPECT_EQ(ma.critic_loss, md.critic_loss);
  EXPECT_TRUE(SameBytes(a.critics().params(), b.critics().params()));
  EXPECT_TRUE(SameBytes(a.critics().target_params(), b.critics().target_params()));
  EXPECT_TRUE(SameBytes(a.critics().params(), d.critics().params()));
  EXPECT_FALSE(SameBytes(a.actor().params(), b.actor().params()));
  EXPECT_NE(ma.actor_loss, mb.actor_loss);
  EXPECT_TRUE(SameBytes(a.actor().params(), d.actor().params()));
  EXPECT_EQ(ma.actor_loss, md.actor_loss);
  EXPECT_NE(a.log_alpha()[0], d.log_alpha()[0]);
  EXPECT_EQ(d.log_alpha()[0], static_cast<float>(std::log(base.init_alpha)));
}

TEST(PbacSwitches, LossTermSwitches) {
  // One update from the same seed and batch: the switches are read through the settings keys,
  // both switches true is the default (the same bytes), and each false one drops its term from
  // the critic loss (and from the critic step) while the reported terms stay the same.
  auto configured = [](std::vector<std::string> flags) {
    PbacCase c = PaperConfig();
    core::Settings s;
    RegisterSettings(s, c);
    s.ApplyFlags(flags);
    return c;
  };
  const PbacCase base = PaperConfig();
  const PbacCase on = configured({"--model.loss_kl_term", "--model.loss_var_offset=true"});
  const PbacCase no_kl = configured({"--no-model.loss_kl_term"});
  const PbacCase no_var = configured({"--model.loss_var_offset=false"});
  EXPECT_TRUE(on.loss_kl_term && on.loss_var_offset);
  EXPECT_TRUE(!no_kl.loss_kl_term && no_kl.loss_var_offset);
  EXPECT_TRUE(no_var.loss_kl_term && !no_var.loss_var_offset);
  core::ThreadPool pool(1);
  Pbac a(base, Dims(base, 1, 1, kSeed)), b(on, Dims(on, 1, 1, kSeed)),
      d(no_kl, Dims(no_kl, 1, 1, kSeed)), e(no_var, Dims(no_var, 1, 1, kSeed));
  const SampledBatch batch = MakeBatch(base.batch_size, 12);
  const PbacUpdateMetrics ma = UpdateAndReport(a, pool, batch),
                          mb = UpdateAndReport(b, pool, batch),
                          md = UpdateAndReport(d, pool, batch),
                          me = UpdateAndReport(e, pool, batch);
  EXPECT_EQ(ma.critic_loss, mb.critic_loss);
  EXPECT_EQ(ma.actor_loss, mb.actor_loss);
  EXPECT_TRUE(SameBytes(a.critics().params(), b.critics().params()));
  EXPECT_TRUE(SameBytes(a.actor().params(), b.actor().params()));
  ASSERT_GT(std::abs(ma.kl_term), 1e-3);
  ASSERT_GT(std::abs(ma.var_offset), 1e-3);
  for (const PbacUpdateMetrics* m : {&md, &me}) {
    EXPECT_EQ(m->emp, ma.emp);
    EXPECT_EQ(m->kl_term, ma.kl_term);
    EXPECT_EQ(m->var_offset, ma.var_offset);
  }
  EXPECT_NE(md.critic_loss, ma.critic_loss);
  EXPECT_EQ(md.critic_loss, ma.emp + ma.var_offset);
  EXPECT_NE(me.critic_loss, ma.critic_loss);
  EXPECT_EQ(me.critic_loss, ma.emp + ma.kl_term);
  EXPECT_FALSE(SameBytes(a.critics().params(), d.critics().params()));
  EXPECT_FALSE(SameBytes(a.critics().params(), e.critics().params()));
  EXPECT_FALSE(SameBytes(d.critics().params(), e.critics().params()));
}

TEST(PbacSettings, LossSwitchKeys) {
  PbacConfig c;
  core::Settings s;
  RegisterSettings(s, c);
  const nlohmann::json j = s.ToJson();
  EXPECT_EQ(j["model"]["loss_kl_term"], true);
  EXPECT_EQ(j["model"]["loss_var_offset"], true);
  const std::string help = s.HelpText();
  EXPECT_NE(help.find("ablation: false drops the kl_term of the PAC-Bayes critic loss "
                      "(algorithms.md §2.3)"),
            std::string::npos)
      << help;
  EXPECT_NE(help.find("ablation: false drops the var_offset of the PAC-Bayes critic loss "
                      "(algorithms.md §2.3)"),
            std::string::npos)
      << help;
  s.ApplyFlags(std::vector<std::string>{"--no-model.loss_kl_term", "--no-model.loss_var_offset"});
  EXPECT_FALSE(c.loss_kl_term);
  EXPECT_FALSE(c.loss_var_offset);
  EXPECT_EQ(s.ToJson()["model"]["loss_kl_term"], false);
}

// ---------------------------------------------------------------------------------------------
// 8: determinism.

struct AgentRun {
  std::vector<float> critic, target, actor;
  float log_alpha = 0;
  std::vector<PbacUpdateMetrics> metrics;
  std::vector<float> actions;
};

AgentRun RunAgent(int threads, uint64_t seed) {
  PbacCase c = PaperConfig(4, 160);  // B >= 128: the actor is split into row tiles
  c.actor_network.hidden_dim = 16;
  c.critic_network.hidden_dim = 16;
  core::ThreadPool pool(threads);
  constexpr int kEnvs = 3;
  Pbac agent(c, Dims(c, kEnvs, 4, seed));
  AgentRun run;
  for (int u = 0; u < 3; ++u) {
    const std::vector<float> obs = RandomObs(kEnvs, 40 + u);
    std::vector<float> actions(kEnvs * kAct);
    std::vector<uint8_t> starts = {uint8_t(u == 0), uint8_t(u != 1), 0};
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    run.actions.insert(run.actions.end(), actions.begin(), actions.end());
    run.metrics.push_back(UpdateAndReport(agent, pool, MakeBatch(c.batch_size, 60 + u)));
  }
  const std::vector<float> obs = RandomObs(4, 99);
  std::vector<float> eval(4 * kAct);
  agent.ActEval(pool, {obs.data(), 4, kObs}, {eval.data(), 4, kAct});
  run.actions.insert(run.actions.end(), eval.begin(), eval.end());
  run.critic = Copy(agent.critics().params());
  run.target = Copy(agent.critics().target_params());
  run.actor = Copy(agent.actor().params());
  run.log_alpha = agent.log_alpha()[0];
  return run;
}

TEST(PbacDeterminism, ThreadCountDoesNotChangeAnything) {
  const AgentRun one = RunAgent(1, kSeed), two = RunAgent(2, kSeed);
  EXPECT_TRUE(SameBytes(one.critic, two.critic));
  EXPECT_TRUE(SameBytes(one.target, two.target));
  EXPECT_TRUE(SameBytes(one.actor, two.actor));
  EXPECT_TRUE(SameBytes(one.actions, two.actions));
  EXPECT_EQ(std::memcmp(&one.log_alpha, &two.log_alpha, sizeof(float)), 0);
  for (size_t u = 0; u < one.metrics.size(); ++u) {
    EXPECT_EQ(one.metrics[u].critic_loss, two.metrics[u].critic_loss);
    EXPECT_EQ(one.metrics[u].actor_loss, two.metrics[u].actor_loss);
    EXPECT_EQ(one.metrics[u].alpha_loss, two.metrics[u].alpha_loss);
  }
  const AgentRun other = RunAgent(1, kSeed + 1);
  EXPECT_FALSE(SameBytes(one.critic, other.critic));
  EXPECT_FALSE(SameBytes(one.actor, other.actor));
  EXPECT_NE(one.metrics[0].critic_loss, other.metrics[0].critic_loss);
}

TEST(PbacDeterminism, PhaseTimerTimesEveryPhaseAndChangesNothing) {
  const PbacCase c = PaperConfig();
  core::ThreadPool pool(2);
  Pbac timed(c, Dims(c, 1, 1, kSeed)), plain(c, Dims(c, 1, 1, kSeed));
  core::PhaseTimer timer(kUpdatePhaseNames);
  constexpr int kUpdates = 3;
  for (int u = 0; u < kUpdates; ++u) {
    const SampledBatch batch = MakeBatch(c.batch_size, 70 + u);
    const PbacUpdateMetrics a = UpdateAndReport(timed, pool, batch, &timer);
    const PbacUpdateMetrics b = UpdateAndReport(plain, pool, batch);
    EXPECT_EQ(a.critic_loss, b.critic_loss);
    EXPECT_EQ(a.actor_loss, b.actor_loss);
    EXPECT_EQ(a.alpha_loss, b.alpha_loss);
  }
  EXPECT_TRUE(SameBytes(Copy(timed.critics().params()), Copy(plain.critics().params())));
  EXPECT_TRUE(SameBytes(Copy(timed.actor().params()), Copy(plain.actor().params())));
  for (int p = 0; p < kNumUpdatePhases; ++p) {
    if (p == kPhaseAuxiliary) {  // PBAC has no auxiliary networks
      EXPECT_EQ(timer.count(p), 0) << timer.name(p);
      continue;
    }
    EXPECT_GE(timer.count(p), kUpdates) << timer.name(p);
    EXPECT_GT(timer.seconds(p), 0.0) << timer.name(p);
  }
}

// A saved agent loaded into a fresh one (same config, dims and seed) continues exactly: same
// actions (training and eval), losses and parameters, and saving equal states gives equal files.
TEST(PbacCheckpoint, LoadedAgentContinuesExactly) {
  PbacCase c = PaperConfig(4, 160);
  c.actor_network.hidden_dim = 16;
  c.critic_network.hidden_dim = 16;
  core::ThreadPool pool(2);
  constexpr int kEnvs = 3;
  const auto dir = std::filesystem::temp_directory_path();
  const auto path = dir / fmt::format("pbac_agent_{}.pbac", ::getpid());
  const auto path2 = dir / fmt::format("pbac_agent_{}_again.pbac", ::getpid());
  Pbac saved(c, Dims(c, kEnvs, 4, kSeed));
  const auto step = [&](Pbac& agent, int u, std::vector<float>& trace) {
    const std::vector<float> obs = RandomObs(kEnvs, 40 + u);
    std::vector<float> actions(kEnvs * kAct), eval(4 * kAct);
    const std::vector<uint8_t> starts = {uint8_t(u % 4 == 0), 0, uint8_t(u % 3 == 0)};
    agent.Act(pool, {obs.data(), kEnvs, kObs}, starts, {actions.data(), kEnvs, kAct});
    const PbacUpdateMetrics m = UpdateAndReport(agent, pool, MakeBatch(c.batch_size, 60 + u));
    const std::vector<float> eval_obs = RandomObs(4, 90 + u);
    agent.ActEval(pool, {eval_obs.data(), 4, kObs}, {eval.data(), 4, kAct});
    trace.insert(trace.end(), actions.begin(), actions.end());
    trace.insert(trace.end(), eval.begin(), eval.end());
    trace.push_back(static_cast<float>(m.critic_loss));
    trace.push_back(static_cast<float>(m.actor_loss));
  };
  std::vector<float> ignored;
  for (int u = 0; u < 7; ++u) step(saved, u, ignored);  // heads mid-schedule, α moved
  {
    core::CheckpointWriter w;
    saved.SaveState(w, "agent");
    w.Commit(path);
    core::CheckpointWriter again;
    saved.SaveState(again, "agent");
    again.Commit(path2);
  }
  std::ifstream a(path, std::ios::binary), b(path2, std::ios::binary);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(a), {}),
            std::string(std::istreambuf_iterator<char>(b), {}));
  Pbac loaded(c, Dims(c, kEnvs, 4, kSeed));
  loaded.LoadState(core::CheckpointReader::Open(path), "agent");
  EXPECT_EQ(loaded.num_updates(), saved.num_updates());
  std::vector<float> trace_saved, trace_loaded;
  for (int u = 7; u < 12; ++u) {
    step(saved, u, trace_saved);
    step(loaded, u, trace_loaded);
  }
  EXPECT_TRUE(SameBytes(trace_saved, trace_loaded));
  EXPECT_TRUE(SameBytes(Copy(saved.critics().params()), Copy(loaded.critics().params())));
  EXPECT_TRUE(SameBytes(Copy(saved.critics().target_params()),
                        Copy(loaded.critics().target_params())));
  EXPECT_TRUE(SameBytes(Copy(saved.actor().params()), Copy(loaded.actor().params())));
  EXPECT_EQ(saved.log_alpha()[0], loaded.log_alpha()[0]);
  // Without the load, the fresh agent would have acted differently.
  Pbac fresh(c, Dims(c, kEnvs, 4, kSeed));
  std::vector<float> trace_fresh;
  for (int u = 7; u < 12; ++u) step(fresh, u, trace_fresh);
  EXPECT_FALSE(SameBytes(trace_saved, trace_fresh));
  // Another shape is refused with the section named.
  PbacCase wider = c;
  wider.critic_network.hidden_dim = 32;
  Pbac other(wider, Dims(wider, kEnvs, 4, kSeed));
  try {
    other.LoadState(core::CheckpointReader::Open(path), "agent");
    ADD_FAILURE() << "no throw";
  } catch (const core::Error& e) {
    EXPECT_EQ(e.kind(), core::ErrorKind::kInputData);
    EXPECT_NE(std::string(e.what()).find("section 'agent.critic.params'"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove(path);
  std::filesystem::remove(path2);
}

// ---------------------------------------------------------------------------------------------
// 9: divergence.

TEST(PbacDivergence, NonFiniteRewardThrowsNumerical) {
  const PbacCase c = PaperConfig();
  core::ThreadPool pool(1);
  for (float bad : {std::nanf(""), INFINITY}) {
    Pbac agent(c, Dims(c, 1, 1, kSeed));
    agent.Update(pool, MakeBatch(c.batch_size, 1));
    agent.Update(pool, MakeBatch(c.batch_size, 2));
    SampledBatch batch = MakeBatch(c.batch_size, 3);
    batch.reward[3] = bad;
    try {
      agent.Update(pool, batch);
      ADD_FAILURE() << "no error for reward " << bad;
    } catch (const core::Error& e) {
      EXPECT_EQ(e.kind(), core::ErrorKind::kNumerical);
      EXPECT_TRUE(Contains(e.what(), "diverged at gradient step 2")) << e.what();
    }
  }
}

}  // namespace
}  // namespace pbac::agents
