#include "agents/td3.h"

#include <algorithm>
#include <cmath>

#include "agents/common.h"
#include "agents/state_io.h"
#include "core/config.h"
#include "core/error.h"
#include "kernels/squashed_gaussian.h"

namespace pbac::agents {

void Td3Config::Validate() const { core::RequireRegisteredRanges(*this); }

void RegisterSettings(core::Settings& s, Td3Config& c) {
  RegisterActorCriticKeys(s, c);
  AddNumCriticsKey(s, &c.num_critics, "critics (the target takes their min)").Range(1, 1024);
  AddPolicyDelayKey(s, &c.policy_delay, "updates per actor step").Min(1);
  AddExplorationNoiseKey(s, &c.exploration_noise, "σ of the acting noise").Min(0);
  s.AddDouble("model.target_noise", &c.target_noise, "σ of the target-policy smoothing noise")
      .Min(0);
  s.AddDouble("model.target_noise_clip", &c.target_noise_clip, "clip of the smoothing noise")
      .Min(0);
  AddTargetPolicyKey(s, &c.target_policy,
                     {{"target_actor", TargetPolicy::kTargetActor},
                      {"online_actor", TargetPolicy::kOnlineActor}},
                     "actor of the Bellman target (online_actor = ObjectRL)");
  s.AddEnum("model.target_update", &c.target_update,
            {{"every_update", CriticTargetUpdate::kEveryUpdate},
             {"with_actor", CriticTargetUpdate::kWithActor}},
            "when the critic targets move (with_actor = the original TD3)");
}

namespace {

CriticEnsembleConfig CriticsOf(const Td3Config& config) {
  return {.num_critics = config.num_critics,
          .network = config.critic_network,
          .adam = {.lr = config.critic_lr},
          .target_init = config.target_init,
          .max_target_subset = 1};  // the actor's first critic
}

ActorConfig ActorOf(const Td3Config& config) {
  return {.num_heads = 1,
          .network = config.actor_network,
          .adam = {.lr = config.actor_lr},
          .kind = ActorKind::kDeterministic,
          .deterministic_clamp = 1.0f,
          .with_target = true};
}

ActorCriticParts PartsOf(const Td3Config& config, const AgentDims& dims) {
  return ActorCriticParts::ForBatch(CriticsOf(config), ActorOf(config), dims);
}

}  // namespace

int64_t Td3::BytesNeeded(const Td3Config& config, const AgentDims& dims) {
  return ActorCriticBytes(PartsOf(config, dims), dims);
}

Td3::Td3(const Td3Config& config, const AgentDims& dims)
    : ActorCriticAgent(config, dims, PartsOf),
      noise_(dims_.seed, dims_.num_envs, /*max_eval_rows=*/0) {
  const size_t B = dims.batch_size, N = config.num_critics, A = dims_.act_dim;
  const size_t rows = std::max<size_t>({B, size_t(dims_.num_envs), size_t(dims_.max_eval_batch)});
  heads_.assign(rows, 0);
  eps_.resize(rows * A);
  next_action_.resize(B * A);
  q_next_.resize(N * B);
  y_.resize(B);
  q_.resize(N * B);
  dq_.resize(N * B);
  a_pi_.resize(B * A);
  q_pi_.resize(N * B);
  dq_pi_.resize(N * B);
  d_a_.resize(B * A);
  ListMetrics();
}

void Td3::ListMetrics() {
  metric_list_ = {{{"critic_loss", last_.critic_loss}, {"actor_loss", last_.actor_loss},
                   {"qf_mean", last_.q_mean}, {"target_mean", last_.target_mean}}};
}

void Td3::Act(core::ThreadPool& pool, core::MatrixView<const float> obs,
              std::span<const uint8_t> episode_start, core::MatrixView<float> actions) {
  CheckActShapes(dims_, obs, episode_start, actions);
  actor_.Forward(pool, obs);
  actor_.SampleRowHeads(heads_.data(), nullptr, actions.data, nullptr);
  for (int i = 0; i < dims_.num_envs; ++i) {
    float* a = actions.row(i);
    kernels::FillStandardNormal(noise_.env(i), {eps_.data(), size_t(dims_.act_dim)});
    for (int j = 0; j < dims_.act_dim; ++j) {
      a[j] = std::clamp(a[j] + static_cast<float>(config_.exploration_noise) * eps_[j], -1.0f,
                        1.0f);
    }
  }
}

void Td3::ActEval(core::ThreadPool& pool, core::MatrixView<const float> obs,
                  core::MatrixView<float> actions) {
  CheckEvalShapes(dims_, obs, actions);
  actor_.Forward(pool, obs);
  actor_.HeadMeans(actions.data);
}

void Td3::StepCritics(core::ThreadPool& pool, const SampledBatch& batch, core::PhaseTimer* timer) {
  const std::span<const float> y(y_.data(), size_t(batch.batch_size));
  last_.critic_loss = StepCriticsOnMse(pool, critics_, batch, y, q_.data(), dq_.data(),
                                       &last_.q_mean, update_index_, timer);
}

void Td3::UpdateTargets(core::ThreadPool& pool, const SampledBatch& /*batch*/,
                        core::PhaseTimer* timer) {
  if (last_.actor_updated || config_.target_update == CriticTargetUpdate::kEveryUpdate) {
    core::PhaseTimer::Switch(timer, kPhasePolyak);
    critics_.UpdateTargets(pool, config_.tau);
  }
}

void Td3::ComputeTarget(core::ThreadPool& pool, const SampledBatch& batch,
                        core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int B = static_cast<int>(batch.batch_size), N = config_.num_critics, A = dims_.act_dim;
  // 1. Target with the smoothed target policy.
  PhaseTimer::Switch(timer, kPhaseTarget);
  kernels::FillStandardNormal({dims_.seed, core::StreamPurpose::kTargetNoise, 0},
                              static_cast<uint64_t>(update_index_), B, A,
                              {eps_.data(), size_t(B) * A}, &pool);
  if (config_.target_policy == TargetPolicy::kTargetActor) {
    actor_.ForwardTarget(pool, batch.next_obs_view());
  } else {
    actor_.Forward(pool, batch.next_obs_view());
  }
  actor_.SampleRowHeads(heads_.data(), nullptr, next_action_.data(), nullptr);
  const float sigma = static_cast<float>(config_.target_noise);
  const float clip = static_cast<float>(config_.target_noise_clip);
  for (size_t i = 0; i < size_t(B) * A; ++i) {
    next_action_[i] = std::clamp(next_action_[i] + std::clamp(sigma * eps_[i], -clip, clip),
                                 -1.0f, 1.0f);
  }
  critics_.TargetQ(pool, batch.next_obs_view(), {next_action_.data(), B, A}, q_next_.data());
  double y_sum = 0;
  for (int b = 0; b < B; ++b) {
    float q_min = q_next_[b];
    for (int k = 1; k < N; ++k) q_min = std::min(q_min, q_next_[size_t(k) * B + b]);
    const double not_done = batch.terminated[b] ? 0.0 : 1.0;
    y_[b] = static_cast<float>(batch.reward[b] + config_.gamma * not_done * q_min);
    y_sum += y_[b];
  }
  last_.target_mean = y_sum / B;
}

// The delayed actor, every policy_delay-th update: −mean_b Q_1(s, μ(s)), the first critic alone.
void Td3::StepActor(core::ThreadPool& pool, const SampledBatch& batch, core::PhaseTimer* timer) {
  using core::PhaseTimer;
  last_.actor_updated = update_index_ % config_.policy_delay == 0;
  if (!last_.actor_updated) return;
  const int B = static_cast<int>(batch.batch_size);
  PhaseTimer::Switch(timer, kPhaseActor);
  actor_.Forward(pool, batch.obs_view());
  actor_.SampleAllHeads(pool, nullptr, a_pi_.data(), nullptr);
  constexpr int kFirstCritic = 0;
  critics_.PolicyQSubset(pool, batch.obs_view(), a_pi_.data(), &kFirstCritic, 1, q_pi_.data());
  double actor_loss = 0;
  for (int b = 0; b < B; ++b) actor_loss -= q_pi_[b];
  last_.actor_loss = actor_loss / B;
  RequireFinite(last_.actor_loss, "actor loss", update_index_);
  std::fill(dq_pi_.begin(), dq_pi_.begin() + B, static_cast<float>(-1.0 / B));
  critics_.PolicyActionGrad(pool, dq_pi_.data(), d_a_.data());
  actor_.Backward(pool, d_a_.data(), nullptr);
  PhaseTimer::Switch(timer, kPhaseOptimizers);
  actor_.Step(pool);
  PhaseTimer::Switch(timer, kPhasePolyak);
  actor_.UpdateTarget(pool, config_.tau);
}

void Td3::VisitState(StateVisit& v) {
  v.Part("critic", critics_).Part("actor", actor_).Here(noise_).Value("updates", update_index_);
  v.Value("last_actor_loss", last_.actor_loss);
}

ExportLayout Td3::Export() {
  ExportLayout layout{.algorithm = "td3", .obs_dim = dims_.obs_dim, .act_dim = dims_.act_dim};
  layout.networks = {{"actor", actor_.mlp().shape(), actor_.params(), false},
                     {"actor_target", actor_.mlp().shape(), actor_.target_params(), false, true},
                     {"critic", critics_.mlp().shape(), critics_.params()},
                     {"critic_target", critics_.mlp().shape(), critics_.target_params(), true,
                      true}};
  layout.metadata = {{"num_critics", std::to_string(config_.num_critics)}};
  layout.informational = {
      {"target_policy",
       config_.target_policy == TargetPolicy::kTargetActor ? "target_actor" : "online_actor"}};
  return layout;
}

std::vector<GemmPass> Td3::UpdateGemms() const {
  const kernels::EnsembleMlpShape& critic = critics_.mlp().shape();
  return ActorCriticGemms(actor_.mlp().shape(), critic, critic, kernels::SubsetShape(critic, 1),
                          dims_.batch_size, dims_.act_dim, config_.policy_delay);
}

}  // namespace pbac::agents
