#include "agents/bootdqnp.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "agents/common.h"
#include "agents/state_io.h"
#include "core/config.h"
#include "core/error.h"
#include "kernels/pbac_loss.h"

namespace pbac::agents {
void BootDqnPConfig::Validate() const { core::RequireRegisteredRanges(*this); }

void RegisterSettings(core::Settings& s, BootDqnPConfig& c) {
  RegisterActorCriticKeys(s, c, " (independent = ADR)");
  AddNumCriticsKey(s, &c.num_critics, "K: critics, priors and actor heads").Range(1, 1024);
  s.AddDouble("model.prior_scale", &c.prior_scale, "β: weight of the frozen prior nets").Min(0);
  AddBootstrapRateKey(s, &c.bootstrap_rate).Min(0).Below(1);
  RegisterHeadScheduleKeys(s, &c.posterior_sampling_rate, &c.head_resample);
}

namespace {

CriticEnsembleConfig CriticsOf(const BootDqnPConfig& config) {
  return {.num_critics = config.num_critics,
          .network = config.critic_network,
          .adam = {.lr = config.critic_lr},
          .target_init = config.target_init,
          .prior_scale = config.prior_scale};
}

ActorConfig ActorOf(const BootDqnPConfig& config) {
  return {.num_heads = config.num_critics,
          .network = config.actor_network,
          .adam = {.lr = config.actor_lr},
          .kind = ActorKind::kDeterministic};
}

ActorCriticParts PartsOf(const BootDqnPConfig& config, const AgentDims& dims) {
  return ActorCriticParts::ForBatch(CriticsOf(config), ActorOf(config), dims);
}

}  // namespace

int64_t BootDqnP::BytesNeeded(const BootDqnPConfig& config, const AgentDims& dims) {
  return ActorCriticBytes(PartsOf(config, dims), dims);
}

BootDqnP::BootDqnP(const BootDqnPConfig& config, const AgentDims& dims)
    : ActorCriticAgent(config, dims, PartsOf),
      schedule_(config.num_critics, config.posterior_sampling_rate, config.head_resample,
                dims_.num_envs, dims_.seed) {
  const size_t B = dims.batch_size, K = config.num_critics, A = dims_.act_dim;
  const size_t rows = std::max<size_t>({B, size_t(dims_.num_envs), size_t(dims_.max_eval_batch)});
  heads_.resize(rows);
  mask_.resize(K * B);
  head_actions_.resize(B * K * A);
  q_next_.resize(K * B);
  y_.resize(K * B);
  q_.resize(K * B);
  dq_.resize(K * B);
  q_pi_.resize(K * B);
  dq_pi_.resize(K * B);
  d_head_actions_.resize(B * K * A);
  head_means_.resize(rows * K * A);
  ListMetrics();
}

void BootDqnP::ListMetrics() {
  metric_list_ = {{{"critic_loss", last_.critic_loss}, {"actor_loss", last_.actor_loss},
                   {"qf_mean", last_.q_mean}, {"target_mean", last_.target_mean},
                   {"mask_fraction", last_.mask_fraction}}};
}

void BootDqnP::Act(core::ThreadPool& pool, core::MatrixView<const float> obs,
                   std::span<const uint8_t> episode_start, core::MatrixView<float> actions) {
  CheckActShapes(dims_, obs, episode_start, actions);
  for (int i = 0; i < dims_.num_envs; ++i) heads_[i] = schedule_.Next(i, episode_start[i] != 0);
  actor_.Forward(pool, obs);
  actor_.SampleRowHeads(heads_.data(), nullptr, actions.data, nullptr);
}

void BootDqnP::ActEval(core::ThreadPool& pool, core::MatrixView<const float> obs,
                       core::MatrixView<float> actions) {
  const int rows = static_cast<int>(obs.rows), K = config_.num_critics, A = dims_.act_dim;
  CheckEvalShapes(dims_, obs, actions);
  actor_.Forward(pool, obs);
  actor_.HeadMeans(head_means_.data());
  for (int r = 0; r < rows; ++r) {
    for (int j = 0; j < A; ++j) {
      double sum = 0;
      for (int k = 0; k < K; ++k) sum += head_means_[(size_t(r) * K + k) * A + j];
      actions.row(r)[j] = static_cast<float>(sum / K);
    }
  }
}

void BootDqnP::ComputeTarget(core::ThreadPool& pool, const SampledBatch& batch,
                             core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int B = static_cast<int>(batch.batch_size), K = config_.num_critics, A = dims_.act_dim;
  const double KB = double(K) * B;
  // 1. Target: critic k at its own head's action.
  PhaseTimer::Switch(timer, kPhaseTarget);
  actor_.Forward(pool, batch.next_obs_view());
  actor_.SampleAllHeads(pool, nullptr, head_actions_.data(), nullptr);
  critics_.TargetQPerCritic(pool, batch.next_obs_view(), head_actions_.data(),
                            kernels::MemberRowLayout::RowMajor(K, A), q_next_.data());
  double y_sum = 0;
  for (int k = 0; k < K; ++k) {
    for (int b = 0; b < B; ++b) {
      const double not_done = batch.terminated[b] ? 0.0 : 1.0;
      const double y = batch.reward[b] + config_.gamma * not_done * q_next_[size_t(k) * B + b];
      y_[size_t(k) * B + b] = static_cast<float>(y);
      y_sum += y;
    }
  }
  last_.target_mean = y_sum / KB;
}

void BootDqnP::StepCritics(core::ThreadPool& pool, const SampledBatch& batch,
                           core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int B = static_cast<int>(batch.batch_size), K = config_.num_critics;
  const double KB = double(K) * B;
  // 2. Masked critic MSE.
  PhaseTimer::Switch(timer, kPhaseCriticForward);
  critics_.ForwardForLoss(pool, batch.obs_view(), batch.action_view(), q_.data());
  PhaseTimer::Switch(timer, kPhaseCriticLoss);
  kernels::DrawBootstrapMask({{dims_.seed, core::StreamPurpose::kBootstrapMask, 0},
                              static_cast<uint64_t>(update_index_), config_.bootstrap_rate},
                             {mask_.data(), K, B});
  double loss = 0, q_sum = 0;
  int64_t kept = 0;
  for (size_t i = 0; i < size_t(K) * B; ++i) {
    const double diff = double{q_[i]} - y_[i];
    const double m = mask_[i] ? 1.0 : 0.0;
    loss += m * diff * diff;
    q_sum += q_[i];
    kept += mask_[i] ? 1 : 0;
    dq_[i] = static_cast<float>(2.0 * m * diff / KB);
  }
  last_.critic_loss = loss / KB;
  last_.q_mean = q_sum / KB;
  last_.mask_fraction = static_cast<double>(kept) / KB;
  BackpropagateAndStepCritics(pool, critics_, last_.critic_loss, dq_.data(), update_index_, timer);
}

void BootDqnP::StepActor(core::ThreadPool& pool, const SampledBatch& batch,
                         core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int B = static_cast<int>(batch.batch_size), K = config_.num_critics, A = dims_.act_dim;
  const double KB = double(K) * B;
  // 3. Actor: head k scored by critic k (prior included).
  PhaseTimer::Switch(timer, kPhaseActor);
  actor_.Forward(pool, batch.obs_view());
  actor_.SampleAllHeads(pool, nullptr, head_actions_.data(), nullptr);
  critics_.PolicyQPerCritic(pool, batch.obs_view(), head_actions_.data(),
                            kernels::MemberRowLayout::RowMajor(K, A), q_pi_.data());
  double actor_loss = 0;
  for (float q : q_pi_) actor_loss -= q;
  last_.actor_loss = actor_loss / KB;
  RequireFinite(last_.actor_loss, "actor loss", update_index_);
  std::fill(dq_pi_.begin(), dq_pi_.end(), static_cast<float>(-1.0 / KB));
  critics_.PolicyActionGrad(pool, dq_pi_.data(), d_head_actions_.data());
  actor_.Backward(pool, d_head_actions_.data(), nullptr);
  PhaseTimer::Switch(timer, kPhaseOptimizers);
  actor_.Step(pool);
}

void BootDqnP::VisitState(StateVisit& v) {
  v.Part("critic", critics_).Part("actor", actor_).Part("heads", schedule_);
  v.Value("updates", update_index_);
}

ExportLayout BootDqnP::Export() {
  ExportLayout layout{.algorithm = "bootdqnp", .obs_dim = dims_.obs_dim, .act_dim = dims_.act_dim};
  const kernels::EnsembleMlpShape& critic = critics_.mlp().shape();
  layout.networks = {{"actor", actor_.mlp().shape(), actor_.params(), false},
                     {"critic", critic, critics_.params()},
                     {"critic_target", critic, critics_.target_params(), true, true}};
  // β = 0 (model.prior_scale) allocates no prior networks: there is nothing to export.
  if (config_.prior_scale > 0) {
    layout.networks.push_back({"critic_prior", critic, critics_.prior_params(), true, true});
  }
  layout.metadata = {{"num_critics", std::to_string(config_.num_critics)},
                     {"prior_scale", fmt::format("{}", config_.prior_scale)}};
  return layout;
}

std::vector<GemmPass> BootDqnP::UpdateGemms() const {
  const kernels::EnsembleMlpShape& actor = actor_.mlp().shape();
  const kernels::EnsembleMlpShape& critic = critics_.mlp().shape();
  const int B = dims_.batch_size, A = dims_.act_dim;
  using G = GemmPass;
  return {{kPhaseTarget, actor, B, G::kForward},
          {kPhaseTarget, critic, B, G::kForward},  // target nets
          {kPhaseTarget, critic, B, G::kForward},  // priors
          {kPhaseCriticForward, critic, B, G::kForward},
          {kPhaseCriticForward, critic, B, G::kForward},
          {kPhaseCriticBackward, critic, B, G::kBackwardParams},
          {kPhaseActor, actor, B, G::kForward},
          {kPhaseActor, critic, B, G::kForward},
          {kPhaseActor, critic, B, G::kForward},
          {kPhaseActor, critic, B, G::kBackwardToInput, A},
          {kPhaseActor, critic, B, G::kBackwardToInput, A},
          {kPhaseActor, actor, B, G::kBackwardParams}};
}

}  // namespace pbac::agents
