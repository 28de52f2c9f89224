#include "agents/pbac.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "agents/common.h"
#include "agents/state_io.h"
#include "core/config.h"
#include "core/error.h"
#include "kernels/pbac_loss.h"
#include "kernels/squashed_gaussian.h"

namespace pbac::agents {
namespace {

constexpr int kEvalSamplesPerHead = 100;  // ObjectRL's eval-mode head: mean of 100 samples

const char* EvalActionName(EvalAction e) {
  switch (e) {
    case EvalAction::kMeanOfHeadMeans: return "mean_of_head_means";
    case EvalAction::kMeanOfOneSamplePerHead: return "mean_of_one_sample_per_head";
    case EvalAction::kMeanOfHeadEvalActions: return "mean_of_head_eval_actions";
  }
  return "unknown";
}

std::array<Metric, 10> NamedMetrics(const PbacUpdateMetrics& m) {
  return {{{"critic_loss", m.critic_loss}, {"emp", m.emp}, {"kl_term", m.kl_term},
           {"var_offset", m.var_offset}, {"actor_loss", m.actor_loss},
           {"alpha_loss", m.alpha_loss}, {"alpha", m.alpha}, {"qf_mean", m.q_mean},
           {"target_mean", m.target_mean}, {"log_pi_mean", m.log_pi_mean}}};
}

}  // namespace

void PbacConfig::Validate() const { core::RequireRegisteredRanges(*this); }

void RegisterSettings(core::Settings& s, PbacConfig& p) {
  RegisterActorCriticKeys(s, p, " (independent = PAC/ADR)");
  // K >= 2: the ensemble variance divides by K - 1.
  AddNumCriticsKey(s, &p.num_critics, "K: critics and actor heads").Range(2, 1024);
  AddBootstrapRateKey(s, &p.bootstrap_rate).Range(0, 1);
  s.AddDouble("model.prior_variance", &p.prior_variance, "σ0²").Above(0);
  s.AddDouble("model.variance_clamp", &p.variance_clamp, "lower clamp of the ensemble variance")
      .Above(0);
  s.AddBool("model.loss_kl_term", &p.loss_kl_term,
            "ablation: false drops the kl_term of the PAC-Bayes critic loss (algorithms.md §2.3)");
  s.AddBool("model.loss_var_offset", &p.loss_var_offset,
            "ablation: false drops the var_offset of the PAC-Bayes critic loss (algorithms.md "
            "§2.3)");
  RegisterHeadScheduleKeys(s, &p.posterior_sampling_rate, &p.head_resample,
                           " (every_call = ObjectRL)");
  RegisterEntropyKeys(s, p);
  s.AddEnum("model.target_head", &p.target_head,
            {{"active", TargetHead::kActive}, {"fresh_uniform", TargetHead::kFreshUniform}},
            "which head feeds the Bellman target (fresh_uniform = ObjectRL)");
  s.AddEnum("model.actor_loss", &p.actor_loss,
            {{"per_head_own_critic", ActorLoss::kPerHeadOwnCritic},
             {"single_random_head_min_all", ActorLoss::kSingleRandomHeadMinAll}},
            "actor objective (single_random_head_min_all = ObjectRL)");
  s.AddEnum("model.actor_kind", &p.actor_kind,
            {{"soft", ActorKind::kSoft}, {"det", ActorKind::kDeterministic}},
            "soft squashed-Gaussian or deterministic tanh heads (det = PAC)");
  AddEvalActionKey(s, &p.eval_action,
                   {{"mean_of_head_means", EvalAction::kMeanOfHeadMeans},
                    {"mean_of_one_sample_per_head", EvalAction::kMeanOfOneSamplePerHead},
                    {"mean_of_head_eval_actions", EvalAction::kMeanOfHeadEvalActions}},
                   "evaluation action: Bayesian model average of the heads");
}

namespace {

CriticEnsembleConfig CriticsOf(const PbacConfig& config) {
  return {.num_critics = config.num_critics,
          .network = config.critic_network,
          .adam = {.lr = config.critic_lr},
          .target_init = config.target_init};
}

ActorConfig ActorOf(const PbacConfig& config) {
  return {.num_heads = config.num_critics,
          .network = config.actor_network,
          .adam = {.lr = config.actor_lr},
          .kind = config.actor_kind};
}

ActorCriticParts PartsOf(const PbacConfig& config, const AgentDims& dims) {
  return ActorCriticParts::ForBatch(CriticsOf(config), ActorOf(config), dims);
}

}  // namespace

int64_t Pbac::BytesNeeded(const PbacConfig& config, const AgentDims& dims) {
  return ActorCriticBytes(PartsOf(config, dims), dims);
}

Pbac::Pbac(const PbacConfig& config, const AgentDims& dims)
    : ActorCriticAgent(config, dims, PartsOf),
      schedule_(config.num_critics, config.posterior_sampling_rate, config.head_resample,
                dims_.num_envs, dims_.seed),
      target_head_rng_(dims_.seed, core::StreamPurpose::kTargetHead, 0),
      noise_(dims_.seed, dims_.num_envs, dims_.max_eval_batch),
      temperature_({.init_alpha = config.init_alpha,
                    .lr = config.alpha_lr,
                    .learn = config.learn_alpha && config.actor_kind == ActorKind::kSoft},
                   config.target_entropy.value_or(-static_cast<double>(dims_.act_dim))) {
  ListMetrics();
  const size_t B = dims.batch_size, K = config.num_critics, A = dims_.act_dim;
  heads_.resize(std::max<size_t>(B, dims_.num_envs));
  eps_row_.resize(std::max<size_t>(B, dims_.num_envs) * A);
  next_action_.resize(B * A);
  next_log_pi_.resize(B);
  q_next_.resize(K * B);
  y_.resize(K * B);
  q_.resize(K * B);
  dq_.resize(K * B);
  eps_all_.resize(B * K * A);
  a_all_.resize(B * K * A);
  log_pi_all_.resize(B * K);
  critic_actions_.resize(B * A);
  q_pi_.resize(K * B);
  dq_pi_.resize(K * B);
  d_critic_actions_.resize(B * A);
  d_a_.resize(B * K * A);
  d_log_pi_.resize(B * K);
  log_pi_selected_.resize(B * K);
  const size_t act_rows = std::max<size_t>(dims_.num_envs, dims_.max_eval_batch);
  act_eps_.resize(act_rows * K * A);
  head_means_.resize(act_rows * K * A);
  action_sum_.resize(act_rows * A);
}

void Pbac::BeginEvaluation(uint64_t evaluation) { noise_.BeginEvaluation(evaluation); }

double Pbac::alpha() const {
  return config_.actor_kind == ActorKind::kSoft ? temperature_.alpha() : 0.0;
}

void Pbac::Act(core::ThreadPool& pool, core::MatrixView<const float> obs,
               std::span<const uint8_t> episode_start, core::MatrixView<float> actions) {
  CheckActShapes(dims_, obs, episode_start, actions);
  for (int i = 0; i < dims_.num_envs; ++i) heads_[i] = schedule_.Next(i, episode_start[i] != 0);
  if (config_.actor_kind == ActorKind::kSoft) {
    for (int i = 0; i < dims_.num_envs; ++i) {
      kernels::FillStandardNormal(noise_.env(i), {&eps_row_[size_t(i) * dims_.act_dim], size_t(dims_.act_dim)});
    }
  }
  actor_.Forward(pool, obs);
  actor_.SampleRowHeads(heads_.data(), eps_row_.data(), actions.data, nullptr);
}

void Pbac::ActEval(core::ThreadPool& pool, core::MatrixView<const float> obs,
                   core::MatrixView<float> actions) {
  const int rows = static_cast<int>(obs.rows);
  CheckEvalShapes(dims_, obs, actions);
  const int K = config_.num_critics, A = dims_.act_dim;
  actor_.Forward(pool, obs);
  std::fill(action_sum_.begin(), action_sum_.begin() + size_t(rows) * A, 0.0);
  const bool sampled = config_.eval_action != EvalAction::kMeanOfHeadMeans &&
                       config_.actor_kind == ActorKind::kSoft;
  const int samples = !sampled ? 1
                      : config_.eval_action == EvalAction::kMeanOfHeadEvalActions
                          ? kEvalSamplesPerHead
                          : 1;
  for (int s = 0; s < samples; ++s) {
    if (sampled) {
      for (int r = 0; r < rows; ++r) {
        kernels::FillStandardNormal(noise_.eval(r), {&act_eps_[size_t(r) * K * A], size_t(K) * A});
      }
      actor_.SampleAllHeads(pool, act_eps_.data(), head_means_.data(), log_pi_all_.data());
    } else {
      actor_.HeadMeans(head_means_.data());
    }
    for (int r = 0; r < rows; ++r) {
      for (int h = 0; h < K; ++h) {
        for (int j = 0; j < A; ++j) {
          action_sum_[size_t(r) * A + j] += head_means_[(size_t(r) * K + h) * A + j];
        }
      }
    }
  }
  const double scale = 1.0 / (static_cast<double>(K) * samples);
  for (int r = 0; r < rows; ++r) {
    for (int j = 0; j < A; ++j) {
      actions.row(r)[j] = static_cast<float>(action_sum_[size_t(r) * A + j] * scale);
    }
  }
}

void Pbac::ComputeTarget(core::ThreadPool& pool, const SampledBatch& batch,
                         core::PhaseTimer* timer) {
  core::PhaseTimer::Switch(timer, kPhaseTarget);
  pending_ = {};  // this update's metrics, filled by its steps
  PbacUpdateMetrics& m = pending_;
  const int B = static_cast<int>(batch.batch_size), K = config_.num_critics, A = dims_.act_dim;
  const int head = config_.target_head == TargetHead::kActive
                       ? schedule_.active_head(0)
                       : static_cast<int>(target_head_rng_.UniformInt(K));
  std::fill(heads_.begin(), heads_.begin() + B, head);
  if (config_.actor_kind == ActorKind::kSoft) {
    kernels::FillStandardNormal({dims_.seed, core::StreamPurpose::kTargetNoise, 0},
                                static_cast<uint64_t>(update_index_), B, A,
                                {eps_row_.data(), size_t(B) * A}, &pool);
  }
  actor_.Forward(pool, batch.next_obs_view());
  actor_.SampleRowHeads(heads_.data(), eps_row_.data(), next_action_.data(), next_log_pi_.data());
  critics_.TargetQ(pool, batch.next_obs_view(), {next_action_.data(), B, A}, q_next_.data());
  const double alpha = this->alpha();
  double target_sum = 0;
  for (int k = 0; k < K; ++k) {
    for (int b = 0; b < B; ++b) {
      const double not_done = batch.terminated[b] ? 0.0 : 1.0;
      const double soft_q = double{q_next_[size_t(k) * B + b]} - alpha * next_log_pi_[b];
      const double y = batch.reward[b] + config_.gamma * not_done * soft_q;
      y_[size_t(k) * B + b] = static_cast<float>(y);
      target_sum += y;
    }
  }
  m.target_mean = target_sum / (static_cast<double>(K) * B);
}

void Pbac::UpdateActorAndAlpha(core::ThreadPool& pool, const SampledBatch& batch,
                               PbacUpdateMetrics& m, core::PhaseTimer* timer) {
  using core::PhaseTimer;
  PhaseTimer::Switch(timer, kPhaseActor);
  const int B = static_cast<int>(batch.batch_size), K = config_.num_critics, A = dims_.act_dim;
  const bool soft = config_.actor_kind == ActorKind::kSoft;
  const double alpha = this->alpha();
  if (soft) {
    kernels::FillStandardNormal({dims_.seed, core::StreamPurpose::kActorNoise, 0},
                                static_cast<uint64_t>(update_index_), B, int64_t{K} * A,
                                {eps_all_.data(), size_t(B) * K * A}, &pool);
  }
  actor_.Forward(pool, batch.obs_view());
  actor_.SampleAllHeads(pool, eps_all_.data(), a_all_.data(), log_pi_all_.data());
  std::fill(d_a_.begin(), d_a_.end(), 0.0f);
  std::fill(d_log_pi_.begin(), d_log_pi_.end(), 0.0f);
  const ActorObjective objective = config_.actor_loss == ActorLoss::kPerHeadOwnCritic
                                        ? PerHeadOwnCriticObjective(pool, batch, alpha)
                                        : MinOverCriticsObjective(pool, batch, alpha);
  const int64_t num_log_pi = objective.num_log_pi;
  m.actor_loss = objective.loss;
  actor_.Backward(pool, d_a_.data(), soft ? d_log_pi_.data() : nullptr);

  double log_pi_sum = 0;
  for (int64_t i = 0; i < num_log_pi; ++i) log_pi_sum += log_pi_selected_[i];
  m.log_pi_mean = log_pi_sum / static_cast<double>(num_log_pi);
  PhaseTimer::Switch(timer, kPhaseOptimizers);
  m.alpha_loss = temperature_.Step({log_pi_selected_.data(), size_t(num_log_pi)});
  actor_.Step(pool);
}

Pbac::ActorObjective Pbac::PerHeadOwnCriticObjective(core::ThreadPool& pool,
                                                     const SampledBatch& batch, double alpha) {
  const int B = static_cast<int>(batch.batch_size), K = config_.num_critics, A = dims_.act_dim;
  double loss = 0;
  // Critic k sees head k's actions.
  const kernels::MemberRowLayout heads = kernels::MemberRowLayout::RowMajor(K, A);
  critics_.PolicyQPerCritic(pool, batch.obs_view(), a_all_.data(), heads, q_pi_.data());
  const double scale = 1.0 / (static_cast<double>(K) * B);
  for (int k = 0; k < K; ++k) {
    for (int b = 0; b < B; ++b) {
      loss += alpha * log_pi_all_[size_t(b) * K + k] - q_pi_[size_t(k) * B + b];
    }
  }
  loss *= scale;
  std::fill(dq_pi_.begin(), dq_pi_.end(), static_cast<float>(-scale));
  critics_.PolicyActionGrad(pool, dq_pi_.data(), d_a_.data());  // into head k's slots
  std::fill(d_log_pi_.begin(), d_log_pi_.begin() + size_t(B) * K,
            static_cast<float>(alpha * scale));
  std::copy(log_pi_all_.begin(), log_pi_all_.begin() + size_t(B) * K, log_pi_selected_.begin());
  return {loss, int64_t{B} * K};
}

Pbac::ActorObjective Pbac::MinOverCriticsObjective(core::ThreadPool& pool,
                                                   const SampledBatch& batch, double alpha) {
  const int B = static_cast<int>(batch.batch_size), K = config_.num_critics, A = dims_.act_dim;
  double loss = 0;
  // ObjectRL: one fresh head j against the min over all critics.
  const int j = static_cast<int>(target_head_rng_.UniformInt(K));
  for (int b = 0; b < B; ++b) {
    std::memcpy(&critic_actions_[size_t(b) * A], &a_all_[(size_t(b) * K + j) * A],
                sizeof(float) * A);
  }
  critics_.PolicyQ(pool, batch.obs_view(), critic_actions_.data(), q_pi_.data());
  std::fill(dq_pi_.begin(), dq_pi_.end(), 0.0f);
  for (int b = 0; b < B; ++b) {
    int argmin = 0;
    for (int k = 1; k < K; ++k) {
      if (q_pi_[size_t(k) * B + b] < q_pi_[size_t(argmin) * B + b]) argmin = k;
    }
    const float log_pi = log_pi_all_[size_t(b) * K + j];
    loss += alpha * log_pi - q_pi_[size_t(argmin) * B + b];
    dq_pi_[size_t(argmin) * B + b] = static_cast<float>(-1.0 / B);
    d_log_pi_[size_t(b) * K + j] = static_cast<float>(alpha / B);
    log_pi_selected_[b] = log_pi;
  }
  loss /= B;
  critics_.PolicyActionGrad(pool, dq_pi_.data(), d_critic_actions_.data());
  for (int b = 0; b < B; ++b) {
    std::memcpy(&d_a_[(size_t(b) * K + j) * A], &d_critic_actions_[size_t(b) * A],
                sizeof(float) * A);
  }
  return {loss, B};
}

void Pbac::VisitState(StateVisit& v) {
  v.Part("critic", critics_).Part("actor", actor_).Part("log_alpha", temperature_);
  v.Part("heads", schedule_).Streams("target_head_rng", {&target_head_rng_, 1}).Here(noise_);
  v.Value("updates", update_index_);
}

void Pbac::StepCritics(core::ThreadPool& pool, const SampledBatch& batch, core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int B = static_cast<int>(batch.batch_size), K = config_.num_critics;
  PbacUpdateMetrics& m = pending_;
  PhaseTimer::Switch(timer, kPhaseCriticForward);
  critics_.ForwardForLoss(pool, batch.obs_view(), batch.action_view(), q_.data());
  PhaseTimer::Switch(timer, kPhaseCriticLoss);
  const kernels::PbacLossTerms terms = kernels::PbacLossDrawnMask(
      {q_.data(), K, B}, {y_.data(), K, B},
      {{dims_.seed, core::StreamPurpose::kBootstrapMask, 0}, static_cast<uint64_t>(update_index_),
       config_.bootstrap_rate},
      {.gamma = config_.gamma,
       .prior_variance = config_.prior_variance,
       .variance_clamp = config_.variance_clamp,
       .kl_term = config_.loss_kl_term,
       .var_offset = config_.loss_var_offset},
      {dq_.data(), K, B}, {}, pool);
  m.critic_loss = terms.loss;
  m.emp = terms.emp;
  m.kl_term = terms.kl_term;
  m.var_offset = terms.var_offset;
  m.variance_clamped = terms.num_clamped;
  double q_sum = 0;
  for (float q : q_) q_sum += q;
  m.q_mean = q_sum / (static_cast<double>(K) * B);
  BackpropagateAndStepCritics(pool, critics_, m.critic_loss, dq_.data(), update_index_, timer);
}

void Pbac::StepActor(core::ThreadPool& pool, const SampledBatch& batch, core::PhaseTimer* timer) {
  PbacUpdateMetrics& m = pending_;
  UpdateActorAndAlpha(pool, batch, m, timer);
  RequireFinite(m.actor_loss, "actor loss", update_index_);
  m.alpha = alpha();
  RequireFinite(m.alpha, "alpha", update_index_);
}

void Pbac::ListMetrics() {
  last_ = pending_;
  metric_list_ = NamedMetrics(pending_);
}

ExportLayout Pbac::Export() {
  ExportLayout layout{.algorithm = "pbac", .obs_dim = dims_.obs_dim, .act_dim = dims_.act_dim};
  layout.networks = {{"actor", actor_.mlp().shape(), actor_.params(), false},
                     {"critic", critics_.mlp().shape(), critics_.params()},
                     {"critic_target", critics_.mlp().shape(), critics_.target_params(), true,
                      true}};
  layout.arrays = {{"log_alpha", temperature_.log_alpha()}};
  layout.metadata = {
      {"num_critics", std::to_string(config_.num_critics)},
      {"actor_kind", config_.actor_kind == ActorKind::kSoft ? "soft" : "det"},
  };
  layout.informational = {{"eval_action", std::string(EvalActionName(config_.eval_action))}};
  return layout;
}

std::vector<GemmPass> Pbac::UpdateGemms() const {
  const kernels::EnsembleMlpShape& critic = critics_.mlp().shape();
  return ActorCriticGemms(actor_.mlp().shape(), critic, critic, critic, dims_.batch_size,
                          dims_.act_dim);
}

}  // namespace pbac::agents
