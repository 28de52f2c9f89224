#include "agents/sac.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "agents/common.h"
#include "agents/state_io.h"
#include "core/config.h"
#include "core/error.h"
#include "kernels/squashed_gaussian.h"

namespace pbac::agents {
namespace {

constexpr int kEvalSamples = 100;  // ObjectRL's eval-mode head: mean of 100 samples

const char* EvalActionName(SacEvalAction e) {
  return e == SacEvalAction::kMean ? "mean" : "sample_mean";
}

}  // namespace

void SacConfig::Validate() const {
  core::RequireRegisteredRanges(*this);
  core::RequireConfig(target_subset <= num_critics, "model.target_subset", target_subset,
                      "an integer in [0, model.num_critics] (0: all critics)");
}

void RegisterSettings(core::Settings& s, SacConfig& c) {
  RegisterActorCriticKeys(s, c, " (independent = ADR)");
  AddNumCriticsKey(s, &c.num_critics, "critics N").Range(1, 1024);
  s.AddInt("model.target_subset", &c.target_subset,
           "critics in the target's min, drawn per update (0: all; REDQ's M; at most "
           "model.num_critics)")
      .Range(0, 1024);
  s.AddEnum("model.subset_draw", &c.subset_draw,
            {{"distinct", SubsetDraw::kDistinct}, {"with_replacement", SubsetDraw::kWithReplacement}},
            "how the target subset is drawn (with_replacement = ADR's REDQ)");
  s.AddEnum("model.actor_reduce", &c.actor_reduce,
            {{"min", CriticReduce::kMin}, {"mean", CriticReduce::kMean}},
            "the actor objective over critics (mean = REDQ)");
  AddPolicyDelayKey(s, &c.policy_delay, "updates per actor and α step").Min(1);
  RegisterEntropyKeys(s, c);
  AddEvalActionKey(s, &c.eval_action,
                   {{"mean", SacEvalAction::kMean}, {"sample_mean", SacEvalAction::kSampleMean}},
                   "evaluation action: tanh(μ), or the mean of 100 samples (ObjectRL)");
}

namespace {

CriticEnsembleConfig CriticsOf(const SacConfig& config) {
  return {.num_critics = config.num_critics,
          .network = config.critic_network,
          .adam = {.lr = config.critic_lr},
          .target_init = config.target_init,
          .max_target_subset = config.target_subset};
}

ActorConfig ActorOf(const SacConfig& config) {
  return {.num_heads = 1,
          .network = config.actor_network,
          .adam = {.lr = config.actor_lr},
          .kind = ActorKind::kSoft};
}

ActorCriticParts PartsOf(const SacConfig& config, const AgentDims& dims) {
  return ActorCriticParts::ForBatch(CriticsOf(config), ActorOf(config), dims);
}

}  // namespace

int64_t Sac::BytesNeeded(const SacConfig& config, const AgentDims& dims) {
  return ActorCriticBytes(PartsOf(config, dims), dims);
}

Sac::Sac(const SacConfig& config, const AgentDims& dims)
    : ActorCriticAgent(config, dims, PartsOf),
      temperature_({.init_alpha = config.init_alpha, .lr = config.alpha_lr,
                    .learn = config.learn_alpha},
                   config.target_entropy.value_or(-static_cast<double>(dims_.act_dim))),
      noise_(dims_.seed, dims_.num_envs, dims_.max_eval_batch),
      member_rng_(dims_.seed, core::StreamPurpose::kMemberDraw, 0) {
  const size_t B = dims.batch_size, N = config.num_critics, A = dims_.act_dim;
  const size_t rows = std::max<size_t>({B, size_t(dims_.num_envs), size_t(dims_.max_eval_batch)});
  target_members_.resize(config.target_subset > 0 ? config.target_subset : N);
  std::iota(target_members_.begin(), target_members_.end(), 0);
  permutation_.resize(N);
  heads_.assign(rows, 0);
  eps_.resize(rows * A);
  next_action_.resize(B * A);
  next_log_pi_.resize(B);
  q_next_.resize(N * B);
  penalty_.resize(B);
  y_.resize(B);
  q_.resize(N * B);
  dq_.resize(N * B);
  a_pi_.resize(B * A);
  log_pi_.resize(B);
  q_pi_.resize(N * B);
  dq_pi_.resize(N * B);
  d_a_.resize(B * A);
  d_log_pi_.resize(B);
  sample_.resize(rows * A);
  action_sum_.resize(rows * A);
  ListMetrics();
}

void Sac::ListMetrics() {
  const SacUpdateMetrics& m = last_;
  metric_list_ = {{"critic_loss", m.critic_loss}, {"actor_loss", m.actor_loss},
                  {"alpha_loss", m.alpha_loss},   {"alpha", m.alpha},
                  {"qf_mean", m.q_mean},          {"target_mean", m.target_mean},
                  {"log_pi_mean", m.log_pi_mean}};
  AppendMetrics(metric_list_);
}

void Sac::Act(core::ThreadPool& pool, core::MatrixView<const float> obs,
              std::span<const uint8_t> episode_start, core::MatrixView<float> actions) {
  CheckActShapes(dims_, obs, episode_start, actions);
  for (int i = 0; i < dims_.num_envs; ++i) {
    kernels::FillStandardNormal(noise_.env(i), {&eps_[size_t(i) * dims_.act_dim], size_t(dims_.act_dim)});
  }
  actor_.Forward(pool, obs);
  actor_.SampleRowHeads(heads_.data(), eps_.data(), actions.data, nullptr);
}

void Sac::ActEval(core::ThreadPool& pool, core::MatrixView<const float> obs,
                  core::MatrixView<float> actions) {
  const int rows = static_cast<int>(obs.rows), A = dims_.act_dim;
  CheckEvalShapes(dims_, obs, actions);
  actor_.Forward(pool, obs);
  if (config_.eval_action == SacEvalAction::kMean) {
    actor_.HeadMeans(actions.data);
    return;
  }
  std::fill(action_sum_.begin(), action_sum_.begin() + size_t(rows) * A, 0.0);
  for (int s = 0; s < kEvalSamples; ++s) {
    for (int r = 0; r < rows; ++r) {
      kernels::FillStandardNormal(noise_.eval(r), {&eps_[size_t(r) * A], size_t(A)});
    }
    actor_.SampleRowHeads(heads_.data(), eps_.data(), sample_.data(), nullptr);
    for (size_t i = 0; i < size_t(rows) * A; ++i) action_sum_[i] += sample_[i];
  }
  for (size_t i = 0; i < size_t(rows) * A; ++i) {
    actions.data[i] = static_cast<float>(action_sum_[i] / kEvalSamples);
  }
}

void Sac::DrawTargetMembers() {
  if (config_.target_subset == 0) return;  // all critics, in order
  const int N = config_.num_critics, M = config_.target_subset;
  if (config_.subset_draw == SubsetDraw::kWithReplacement) {
    for (int i = 0; i < M; ++i) target_members_[i] = static_cast<int>(member_rng_.UniformInt(N));
    return;
  }
  // The first M of a uniform permutation (partial Fisher-Yates over 0..N-1).
  std::iota(permutation_.begin(), permutation_.end(), 0);
  for (int i = 0; i < M; ++i) {
    const int j = i + static_cast<int>(member_rng_.UniformInt(N - i));
    std::swap(permutation_[i], permutation_[j]);
    target_members_[i] = permutation_[i];
  }
}

void Sac::ComputeTarget(core::ThreadPool& pool, const SampledBatch& batch,
                        core::PhaseTimer* timer) {
  core::PhaseTimer::Switch(timer, kPhaseTarget);
  const int B = static_cast<int>(batch.batch_size), A = dims_.act_dim;
  kernels::FillStandardNormal({dims_.seed, core::StreamPurpose::kTargetNoise, 0},
                              static_cast<uint64_t>(update_index_), B, A,
                              {eps_.data(), size_t(B) * A}, &pool);
  actor_.Forward(pool, batch.next_obs_view());
  actor_.SampleRowHeads(heads_.data(), eps_.data(), next_action_.data(), next_log_pi_.data());
  DrawTargetMembers();
  const int members = static_cast<int>(target_members_.size());
  if (config_.target_subset > 0) {
    critics_.TargetQSubset(pool, batch.next_obs_view(), {next_action_.data(), B, A},
                           target_members_.data(), members, q_next_.data());
  } else {
    critics_.TargetQ(pool, batch.next_obs_view(), {next_action_.data(), B, A}, q_next_.data());
  }
  std::fill(penalty_.begin(), penalty_.end(), 0.0f);
  if (has_target_penalty()) {
    TargetPenalty(pool, batch.next_obs_view(), {next_action_.data(), B, A}, penalty_.data());
  }
  const double alpha = temperature_.alpha();
  double sum = 0;
  for (int b = 0; b < B; ++b) {
    float q_min = q_next_[b];
    for (int i = 1; i < members; ++i) q_min = std::min(q_min, q_next_[size_t(i) * B + b]);
    const double not_done = batch.terminated[b] ? 0.0 : 1.0;
    const double soft_v = double{q_min} - alpha * next_log_pi_[b] - penalty_[b];
    y_[b] = static_cast<float>(batch.reward[b] + config_.gamma * not_done * soft_v);
    sum += y_[b];
  }
  last_.target_mean = sum / B;
}

void Sac::UpdateActorAndAlpha(core::ThreadPool& pool, const SampledBatch& batch,
                              core::PhaseTimer* timer) {
  using core::PhaseTimer;
  PhaseTimer::Switch(timer, kPhaseActor);
  const int B = static_cast<int>(batch.batch_size), N = config_.num_critics, A = dims_.act_dim;
  const double alpha = temperature_.alpha();
  kernels::FillStandardNormal({dims_.seed, core::StreamPurpose::kActorNoise, 0},
                              static_cast<uint64_t>(update_index_), B, A,
                              {eps_.data(), size_t(B) * A}, &pool);
  actor_.Forward(pool, batch.obs_view());
  actor_.SampleAllHeads(pool, eps_.data(), a_pi_.data(), log_pi_.data());
  critics_.PolicyQ(pool, batch.obs_view(), a_pi_.data(), q_pi_.data());
  std::fill(dq_pi_.begin(), dq_pi_.end(), 0.0f);
  double loss = 0, log_pi_sum = 0;
  for (int b = 0; b < B; ++b) {
    double q_term = 0;
    if (config_.actor_reduce == CriticReduce::kMin) {
      int argmin = 0;
      for (int k = 1; k < N; ++k) {
        if (q_pi_[size_t(k) * B + b] < q_pi_[size_t(argmin) * B + b]) argmin = k;
      }
      q_term = q_pi_[size_t(argmin) * B + b];
      dq_pi_[size_t(argmin) * B + b] = static_cast<float>(-1.0 / B);
    } else {
      for (int k = 0; k < N; ++k) {
        q_term += q_pi_[size_t(k) * B + b];
        dq_pi_[size_t(k) * B + b] = static_cast<float>(-1.0 / (double(N) * B));
      }
      q_term /= N;
    }
    loss += alpha * log_pi_[b] - q_term;
    log_pi_sum += log_pi_[b];
    d_log_pi_[b] = static_cast<float>(alpha / B);
  }
  last_.actor_loss = loss / B;
  last_.log_pi_mean = log_pi_sum / B;
  critics_.PolicyActionGrad(pool, dq_pi_.data(), d_a_.data());
  actor_.Backward(pool, d_a_.data(), d_log_pi_.data());
  RequireFinite(last_.actor_loss, "actor loss", update_index_);
  PhaseTimer::Switch(timer, kPhaseOptimizers);
  actor_.Step(pool);
  last_.alpha_loss = temperature_.Step({log_pi_.data(), size_t(B)});
}

void Sac::StepCritics(core::ThreadPool& pool, const SampledBatch& batch, core::PhaseTimer* timer) {
  const std::span<const float> y(y_.data(), size_t(batch.batch_size));
  last_.critic_loss = StepCriticsOnMse(pool, critics_, batch, y, q_.data(), dq_.data(),
                                       &last_.q_mean, update_index_, timer);
}

void Sac::StepActor(core::ThreadPool& pool, const SampledBatch& batch, core::PhaseTimer* timer) {
  last_.actor_updated = update_index_ % config_.policy_delay == 0;
  if (last_.actor_updated) UpdateActorAndAlpha(pool, batch, timer);
  last_.alpha = temperature_.alpha();
  RequireFinite(last_.alpha, "alpha", update_index_);
}

void Sac::UpdateTargets(core::ThreadPool& pool, const SampledBatch& batch,
                        core::PhaseTimer* timer) {
  using core::PhaseTimer;
  PhaseTimer::Switch(timer, kPhasePolyak);
  critics_.UpdateTargets(pool, config_.tau);
  PhaseTimer::Switch(timer, kPhaseAuxiliary);
  AuxiliaryUpdate(pool, batch);
}

void Sac::VisitState(StateVisit& v) {
  v.Part("critic", critics_).Part("actor", actor_).Part("log_alpha", temperature_).Here(noise_);
  v.Streams("member_rng", {&member_rng_, 1}).Value("updates", update_index_);
  std::array actor_metrics{last_.actor_loss, last_.alpha_loss, last_.log_pi_mean};
  v.Value("last_actor_metrics", actor_metrics);
  if (v.loading()) {
    last_.actor_loss = actor_metrics[0];
    last_.alpha_loss = actor_metrics[1];
    last_.log_pi_mean = actor_metrics[2];
    ListMetrics();
  }
}

ExportLayout Sac::Export() {
  ExportLayout layout{.algorithm = config_.algorithm, .obs_dim = dims_.obs_dim, .act_dim = dims_.act_dim};
  layout.networks = {{"actor", actor_.mlp().shape(), actor_.params(), false},
                     {"critic", critics_.mlp().shape(), critics_.params()},
                     {"critic_target", critics_.mlp().shape(), critics_.target_params(), true,
                      true}};
  layout.arrays = {{"log_alpha", temperature_.log_alpha()}};
  layout.metadata = {{"num_critics", std::to_string(config_.num_critics)}};
  layout.informational = {{"eval_action", EvalActionName(config_.eval_action)}};
  return layout;
}

std::vector<GemmPass> Sac::UpdateGemms() const {
  const kernels::EnsembleMlpShape& critic = critics_.mlp().shape();
  const kernels::EnsembleMlpShape target =
      config_.target_subset > 0 ? kernels::SubsetShape(critic, config_.target_subset) : critic;
  return ActorCriticGemms(actor_.mlp().shape(), target, critic, critic, dims_.batch_size,
                          dims_.act_dim, config_.policy_delay);
}

}  // namespace pbac::agents
