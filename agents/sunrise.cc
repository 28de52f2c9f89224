#include "agents/sunrise.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "agents/common.h"
#include "agents/state_io.h"
#include "core/config.h"
#include "core/error.h"
#include "kernels/squashed_gaussian.h"

namespace pbac::agents {

void SunriseConfig::Validate() const { core::RequireRegisteredRanges(*this); }

void RegisterSettings(core::Settings& s, SunriseConfig& c) {
  RegisterActorCriticKeys(s, c);
  s.AddInt("model.num_members", &c.num_members, "N: SAC agents in the ensemble").Range(1, 512);
  s.AddDouble("model.temperature", &c.temperature, "T of the weighted Bellman backup").Min(0);
  s.AddDouble("model.ucb_lambda", &c.ucb_lambda,
              "λ of UCB action selection (0: one random member per episode)")
      .Min(0);
  s.AddDouble("model.mask_probability", &c.mask_probability,
              "Bernoulli mean of the insertion masks")
      .Above(0)
      .Max(1);
  RegisterEntropyKeys(s, c);
}

namespace {

CriticEnsembleConfig CriticsOf(const SunriseConfig& config) {
  return {.num_critics = 2 * config.num_members,
          .network = config.critic_network,
          .adam = {.lr = config.critic_lr}};
}

// The critics also score every member's acting actions (num_members x num_envs rows).
int CriticRows(const SunriseConfig& config, const AgentDims& dims) {
  return std::max(dims.batch_size, config.num_members * dims.num_envs);
}

ActorConfig ActorOf(const SunriseConfig& config) {
  return {.num_members = config.num_members,
          .num_heads = 1,
          .network = config.actor_network,
          .adam = {.lr = config.actor_lr},
          .kind = ActorKind::kSoft};
}

ActorCriticParts PartsOf(const SunriseConfig& config, const AgentDims& dims) {
  return {.critics = CriticsOf(config),
          .critic_rows = CriticRows(config, dims),
          .actor = ActorOf(config),
          .actor_rows = ActorRows(dims)};
}

}  // namespace

int64_t Sunrise::BytesNeeded(const SunriseConfig& config, const AgentDims& dims) {
  return ActorCriticBytes(PartsOf(config, dims), dims);
}

Sunrise::Sunrise(const SunriseConfig& config, const AgentDims& dims)
    : ActorCriticAgent(config, dims, PartsOf),
      target_entropy_(config.target_entropy.value_or(-static_cast<double>(dims.act_dim))),
      noise_(dims_.seed, dims_.num_envs, /*max_eval_rows=*/0),
      episode_member_(config.num_members, std::numeric_limits<int>::max(),
                      HeadResample::kPsrAndEpisode, dims_.num_envs, dims_.seed),
      mask_rng_(dims_.seed, core::StreamPurpose::kBootstrapMask, 1),
      log_alpha_(config.num_members, static_cast<float>(std::log(config.init_alpha))),
      alpha_adam_(kernels::MakeAdamState(config.num_members)) {
  const size_t N = config.num_members, B = dims.batch_size, A = dims_.act_dim;
  const size_t rows = std::max<size_t>({B, size_t(dims_.num_envs), size_t(dims_.max_eval_batch)});
  acting_.resize(dims_.num_envs);
  eps_.resize(N * rows * A);
  a_all_.resize(N * rows * A);
  log_pi_.resize(N * rows);
  q_next_.resize(2 * N * B);
  q_.resize(2 * N * std::max(B, N * dims_.num_envs));
  y_.resize(N * B);
  dq_.resize(2 * N * B);
  weights_.resize(B);
  obs_rep_.resize(N * dims_.num_envs * dims_.obs_dim);
  q_act_.resize(2 * N * B);
  d_a_.resize(N * B * A);
  d_log_pi_.resize(N * B);
  alpha_grad_.resize(N);
  head_means_.resize(N * rows * A);
  denominators_.resize(N);
  ListMetrics();
}

void Sunrise::ListMetrics() {
  const SunriseUpdateMetrics& m = last_;
  metric_list_ = {{{"critic_loss", m.critic_loss}, {"actor_loss", m.actor_loss},
                   {"alpha_loss", m.alpha_loss}, {"alpha", m.alpha}, {"qf_mean", m.q_mean},
                   {"target_mean", m.target_mean}, {"weight_mean", m.weight_mean},
                   {"log_pi_mean", m.log_pi_mean}}};
}

void Sunrise::DrawInsertionMasks(int rows, std::span<uint8_t> masks) {
  const int N = config_.num_members;
  PBAC_CHECK(masks.size() == size_t(rows) * N, "DrawInsertionMasks: {} bytes for {} rows",
             masks.size(), rows);
  for (int r = 0; r < rows; ++r) {
    uint8_t* m = &masks[size_t(r) * N];
    bool any = false;
    for (int i = 0; i < N; ++i) {
      m[i] = mask_rng_.Bernoulli(config_.mask_probability) ? 1 : 0;
      any = any || m[i];
    }
    if (!any) m[mask_rng_.UniformInt(N)] = 1;
  }
}

void Sunrise::Act(core::ThreadPool& pool, core::MatrixView<const float> obs,
                  std::span<const uint8_t> episode_start, core::MatrixView<float> actions) {
  const int E = dims_.num_envs, N = config_.num_members, A = dims_.act_dim, S = dims_.obs_dim;
  CheckActShapes(dims_, obs, episode_start, actions);
  // Member i's noise for env e comes from env e's stream: [N x E x A].
  for (int e = 0; e < E; ++e) {
    for (int i = 0; i < N; ++i) {
      kernels::FillStandardNormal(noise_.env(e), {&eps_[(size_t(i) * E + e) * A], size_t(A)});
    }
  }
  actor_.Forward(pool, obs);
  actor_.SampleAllHeads(pool, eps_.data(), a_all_.data(), log_pi_.data());
  if (config_.ucb_lambda > 0) {
    // Every member's proposal under all 2N online critics: rows i·E + e.
    for (int i = 0; i < N; ++i) {
      for (int e = 0; e < E; ++e) {
        std::memcpy(&obs_rep_[(size_t(i) * E + e) * S], obs.row(e), sizeof(float) * S);
      }
    }
    const int rows = N * E;
    critics_.PolicyQ(pool, {obs_rep_.data(), rows, S}, a_all_.data(), q_.data());
    for (int e = 0; e < E; ++e) {
      double best = -std::numeric_limits<double>::infinity();
      for (int i = 0; i < N; ++i) {
        double sum = 0, sq = 0;
        for (int k = 0; k < 2 * N; ++k) {
          const double q = q_[size_t(k) * rows + size_t(i) * E + e];
          sum += q;
          sq += q * q;
        }
        const double mean = sum / (2 * N);
        const double std = std::sqrt(std::max(0.0, sq / (2 * N) - mean * mean));
        const double score = mean + config_.ucb_lambda * std;
        if (score > best) {
          best = score;
          acting_[e] = i;
        }
      }
    }
  } else {
    for (int e = 0; e < E; ++e) acting_[e] = episode_member_.Next(e, episode_start[e] != 0);
  }
  for (int e = 0; e < E; ++e) {
    std::memcpy(actions.row(e), &a_all_[(size_t(acting_[e]) * E + e) * A], sizeof(float) * A);
  }
}

void Sunrise::ActEval(core::ThreadPool& pool, core::MatrixView<const float> obs,
                      core::MatrixView<float> actions) {
  const int R = static_cast<int>(obs.rows), N = config_.num_members, A = dims_.act_dim;
  CheckEvalShapes(dims_, obs, actions);
  actor_.Forward(pool, obs);
  actor_.HeadMeans(head_means_.data());  // [N x R x A]
  for (int r = 0; r < R; ++r) {
    for (int j = 0; j < A; ++j) {
      double sum = 0;
      for (int i = 0; i < N; ++i) sum += head_means_[(size_t(i) * R + r) * A + j];
      actions.row(r)[j] = static_cast<float>(sum / N);
    }
  }
}

namespace {

// Whether sample b was inserted for member i (its bootstrap mask, drawn at insertion), as 0 or 1.
double MaskOf(const SampledBatch& batch, int N, int b, int i) {
  return batch.masks[size_t(b) * N + i] ? 1.0 : 0.0;
}

}  // namespace

void Sunrise::ComputeTarget(core::ThreadPool& pool, const SampledBatch& batch,
                            core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int B = static_cast<int>(batch.batch_size), N = config_.num_members, A = dims_.act_dim;
  // Each member's share of the batch (its masks), for its losses' denominators.
  for (int i = 0; i < N; ++i) {
    double count = 0;
    for (int b = 0; b < B; ++b) count += MaskOf(batch, N, b, i);
    denominators_[i] = count + 1;
  }
  // 1. Weighted Bellman targets.
  PhaseTimer::Switch(timer, kPhaseTarget);
  kernels::FillStandardNormal({dims_.seed, core::StreamPurpose::kTargetNoise, 0},
                              static_cast<uint64_t>(update_index_), int64_t{N} * B, A,
                              {eps_.data(), size_t(N) * B * A}, &pool);
  actor_.Forward(pool, batch.next_obs_view());
  actor_.SampleAllHeads(pool, eps_.data(), a_all_.data(), log_pi_.data());
  critics_.TargetQPerCritic(pool, batch.next_obs_view(), a_all_.data(), MembersTwoCriticsEach(B),
                            q_next_.data());
  double y_sum = 0, w_sum = 0;
  for (int b = 0; b < B; ++b) {
    double sum = 0, sq = 0;
    for (int k = 0; k < 2 * N; ++k) {
      const double q = q_next_[size_t(k) * B + b];
      sum += q;
      sq += q * q;
    }
    const double mean = sum / (2 * N);
    const double sigma = std::sqrt(std::max(0.0, sq / (2 * N) - mean * mean));
    const double w = 1.0 / (1.0 + std::exp(config_.temperature * sigma)) + 0.5;  // sigmoid(−Tσ)
    weights_[b] = static_cast<float>(w);
    w_sum += w;
    const double not_done = batch.terminated[b] ? 0.0 : 1.0;
    for (int i = 0; i < N; ++i) {
      const double q_min = std::min(q_next_[(2 * size_t(i)) * B + b],
                                    q_next_[(2 * size_t(i) + 1) * B + b]);
      const double alpha = std::exp(double{log_alpha_[i]});
      const double y = batch.reward[b] +
                       config_.gamma * not_done * (q_min - alpha * log_pi_[size_t(i) * B + b]);
      y_[size_t(i) * B + b] = static_cast<float>(y);
      y_sum += y;
    }
  }
  last_.target_mean = y_sum / (double(N) * B);
  last_.weight_mean = w_sum / B;
}

void Sunrise::StepCritics(core::ThreadPool& pool, const SampledBatch& batch,
                          core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int B = static_cast<int>(batch.batch_size), N = config_.num_members;
  // 2. Masked, weighted critic losses.
  PhaseTimer::Switch(timer, kPhaseCriticForward);
  critics_.ForwardForLoss(pool, batch.obs_view(), batch.action_view(), q_.data());
  PhaseTimer::Switch(timer, kPhaseCriticLoss);
  double loss = 0, q_sum = 0;
  for (int k = 0; k < 2 * N; ++k) {
    const int i = k / 2;
    for (int b = 0; b < B; ++b) {
      const double q = q_[size_t(k) * B + b];
      const double diff = q - y_[size_t(i) * B + b];
      const double mw = MaskOf(batch, N, b, i) * weights_[b];
      loss += mw * diff * diff / denominators_[i];
      dq_[size_t(k) * B + b] = static_cast<float>(2.0 * mw * diff / denominators_[i]);
      q_sum += q;
    }
  }
  last_.critic_loss = loss / N;
  last_.q_mean = q_sum / (2.0 * N * B);
  BackpropagateAndStepCritics(pool, critics_, last_.critic_loss, dq_.data(), update_index_, timer);
}

void Sunrise::StepActor(core::ThreadPool& pool, const SampledBatch& batch,
                                        core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int B = static_cast<int>(batch.batch_size), N = config_.num_members, A = dims_.act_dim;
  // 3. Actors, each against the min of its own two critics, masked.
  PhaseTimer::Switch(timer, kPhaseActor);
  kernels::FillStandardNormal({dims_.seed, core::StreamPurpose::kActorNoise, 0},
                              static_cast<uint64_t>(update_index_), int64_t{N} * B, A,
                              {eps_.data(), size_t(N) * B * A}, &pool);
  actor_.Forward(pool, batch.obs_view());
  actor_.SampleAllHeads(pool, eps_.data(), a_all_.data(), log_pi_.data());
  critics_.PolicyQPerCritic(pool, batch.obs_view(), a_all_.data(), MembersTwoCriticsEach(B),
                            q_act_.data());
  std::fill(dq_.begin(), dq_.end(), 0.0f);
  double actor_loss = 0, log_pi_sum = 0, alpha_loss = 0;
  for (int i = 0; i < N; ++i) {
    const double alpha = std::exp(double{log_alpha_[i]});
    double grad_log_alpha = 0;
    for (int b = 0; b < B; ++b) {
      const size_t c0 = (2 * size_t(i)) * B + b, c1 = c0 + B;
      const size_t argmin = q_act_[c1] < q_act_[c0] ? c1 : c0;
      const double m = MaskOf(batch, N, b, i) / denominators_[i];
      const double log_pi = log_pi_[size_t(i) * B + b];
      actor_loss += m * (alpha * log_pi - q_act_[argmin]);
      dq_[argmin] = static_cast<float>(-m);
      d_log_pi_[size_t(i) * B + b] = static_cast<float>(m * alpha);
      grad_log_alpha -= m * (log_pi + target_entropy_);
      log_pi_sum += log_pi;
    }
    alpha_grad_[i] = static_cast<float>(grad_log_alpha);
    alpha_loss += log_alpha_[i] * grad_log_alpha;  // L_α,i = log α_i · dL_α,i/dlog α_i
  }
  last_.actor_loss = actor_loss / N;
  last_.alpha_loss = alpha_loss / N;
  last_.log_pi_mean = log_pi_sum / (double(N) * B);
  RequireFinite(last_.actor_loss, "actor loss", update_index_);
  // Each member's action gradient, the sum over its two critics.
  critics_.PolicyActionGrad(pool, dq_.data(), d_a_.data());
  actor_.Backward(pool, d_a_.data(), d_log_pi_.data());
  PhaseTimer::Switch(timer, kPhaseOptimizers);
  actor_.Step(pool);
  // 4. Temperatures.
  kernels::AdamStep({.lr = config_.alpha_lr}, alpha_adam_, log_alpha_, alpha_grad_);
  double alpha_sum = 0;
  for (float la : log_alpha_) alpha_sum += std::exp(double{la});
  last_.alpha = alpha_sum / N;
  RequireFinite(last_.alpha, "alpha", update_index_);
}

void Sunrise::VisitState(StateVisit& v) {
  v.Part("critic", critics_).Part("actor", actor_);
  v.Array("log_alpha", log_alpha_).Adam("log_alpha", alpha_adam_).Here(noise_);
  v.Part("episode_member", episode_member_).Streams("mask_rng", {&mask_rng_, 1});
  v.Value("updates", update_index_);
}

ExportLayout Sunrise::Export() {
  ExportLayout layout{.algorithm = "sunrise", .obs_dim = dims_.obs_dim, .act_dim = dims_.act_dim};
  const kernels::EnsembleMlpShape& critic = critics_.mlp().shape();
  layout.networks = {{"actor", actor_.mlp().shape(), actor_.params()},
                     {"critic", critic, critics_.params()},
                     {"critic_target", critic, critics_.target_params(), true, true}};
  layout.arrays = {{"log_alpha", log_alpha_}};
  layout.metadata = {{"num_members", std::to_string(config_.num_members)}};
  return layout;
}

std::vector<GemmPass> Sunrise::UpdateGemms() const {
  const kernels::EnsembleMlpShape& critic = critics_.mlp().shape();
  return ActorCriticGemms(actor_.mlp().shape(), critic, critic, critic, dims_.batch_size,
                          dims_.act_dim);
}

}  // namespace pbac::agents
