#include "agents/ben.h"

#include <algorithm>
#include <cmath>

#include "agents/common.h"
#include "agents/state_io.h"
#include "core/config.h"
#include "core/error.h"
#include "kernels/pbac_loss.h"
#include "kernels/squashed_gaussian.h"

namespace pbac::agents {
namespace {

constexpr float kActionClamp = 0.9999f;
constexpr double kVarianceMin = 1e-4, kVarianceMax = 10.0;        // V_q, V_y, var_a
constexpr double kTargetVarMin = 0.01, kTargetVarMax = 100.0;     // y_v

}  // namespace

void BenConfig::Validate() const { core::RequireRegisteredRanges(*this); }

void RegisterSettings(core::Settings& s, BenConfig& c) {
  RegisterActorCriticKeys(s, c, " (independent = ADR)");
  // K >= 2: K−1 Gaussian members and a deterministic one.
  AddNumCriticsKey(s, &c.num_critics, "K: K−1 Gaussian critics and one deterministic Q-network")
      .Range(2, 1024);
  AddBootstrapRateKey(s, &c.bootstrap_rate).Min(0).Below(1);
  AddExplorationNoiseKey(s, &c.exploration_noise,
                         "σ of the noise added to tanh outputs when training")
      .Min(0);
  s.AddEnum("model.target_variance", &c.target_variance,
            {{"exp_of_variance", BenTargetVariance::kExpOfVariance},
             {"variance", BenTargetVariance::kVariance}},
            "V_y: clip(exp(y_v)) as the code has it, or clip(y_v)");
  s.AddEnum("model.kl_log_ratio", &c.kl_log_ratio,
            {{"no_half", BenKlLogRatio::kNoHalf}, {"half", BenKlLogRatio::kHalf}},
            "log-ratio term of the KL: without ½ as coded, or the Gaussian KL's ½");
  AddTargetPolicyKey(s, &c.target_policy,
                     {{"online_noisy", BenTargetPolicy::kOnlineNoisy},
                      {"target_actor", BenTargetPolicy::kTargetActor}},
                     "actor of the Bellman target (the code's target actor is never read)");
}

namespace {

CriticEnsembleConfig CriticsOf(const BenConfig& config) {
  return {.num_critics = config.num_critics,
          .network = config.critic_network,
          .adam = {.lr = config.critic_lr},
          .target_init = config.target_init,
          .outputs = 2,
          .max_target_subset = 1};  // the actor's deterministic member
}

ActorConfig ActorOf(const BenConfig& config) {
  return {.num_heads = 1,
          .network = config.actor_network,
          .adam = {.lr = config.actor_lr},
          .kind = ActorKind::kDeterministic,
          .deterministic_clamp = 1.0f,  // the clamp comes after the noise
          .with_target = true};
}

ActorCriticParts PartsOf(const BenConfig& config, const AgentDims& dims) {
  return ActorCriticParts::ForBatch(CriticsOf(config), ActorOf(config), dims);
}

}  // namespace

int64_t Ben::BytesNeeded(const BenConfig& config, const AgentDims& dims) {
  return ActorCriticBytes(PartsOf(config, dims), dims);
}

Ben::Ben(const BenConfig& config, const AgentDims& dims)
    : ActorCriticAgent(config, dims, PartsOf),
      noise_(dims_.seed, dims_.num_envs, /*max_eval_rows=*/0) {
  const size_t B = dims.batch_size, K = config.num_critics, A = dims_.act_dim;
  const size_t rows = std::max<size_t>({B, size_t(dims_.num_envs), size_t(dims_.max_eval_batch)});
  heads_.assign(rows, 0);
  mask_.resize((K - 1) * B);
  keep_.resize(rows * A);
  eps_.resize(rows * A);
  next_action_.resize(B * A);
  out_next_.resize(K * B * 2);
  y_mu_.resize(B);
  v_y_.resize(B);
  out_.resize(K * B * 2);
  d_out_.resize(K * B * 2);
  a_pi_.resize(B * A);
  q_pi_.resize(B * 2);
  dq_pi_.resize(B * 2);
  d_a_.resize(B * A);
  ListMetrics();
}

void Ben::ListMetrics() {
  const BenUpdateMetrics& m = last_;
  metric_list_ = {{{"critic_loss", m.critic_loss}, {"kl_loss", m.kl_loss},
                   {"consistency_loss", m.consistency_loss}, {"actor_loss", m.actor_loss},
                   {"qf_mean", m.q_mean}, {"target_mean", m.target_mean},
                   {"target_variance", m.target_variance}}};
}

void Ben::NoisyActions(const float* eps, int rows, float* a, uint8_t* keep) {
  actor_.SampleRowHeads(heads_.data(), nullptr, a, nullptr);  // tanh(o)
  const float sigma = static_cast<float>(config_.exploration_noise);
  for (size_t i = 0; i < size_t(rows) * dims_.act_dim; ++i) {
    const float noisy = a[i] + sigma * eps[i];
    if (keep) keep[i] = std::abs(noisy) <= kActionClamp;  // torch.clamp passes the bounds
    a[i] = std::clamp(noisy, -kActionClamp, kActionClamp);
  }
}

void Ben::Act(core::ThreadPool& pool, core::MatrixView<const float> obs,
              std::span<const uint8_t> episode_start, core::MatrixView<float> actions) {
  CheckActShapes(dims_, obs, episode_start, actions);
  for (int i = 0; i < dims_.num_envs; ++i) {
    kernels::FillStandardNormal(noise_.env(i), {&eps_[size_t(i) * dims_.act_dim], size_t(dims_.act_dim)});
  }
  actor_.Forward(pool, obs);
  NoisyActions(eps_.data(), dims_.num_envs, actions.data, nullptr);
}

void Ben::ActEval(core::ThreadPool& pool, core::MatrixView<const float> obs,
                  core::MatrixView<float> actions) {
  CheckEvalShapes(dims_, obs, actions);
  actor_.Forward(pool, obs);
  actor_.HeadMeans(actions.data);  // tanh(o): no noise, no clamp
}

namespace {

// A member's mean and log-variance outputs at row b of a [K x B x 2] critic output.
double Mu(const std::vector<float>& out, int B, int k, int b) {
  return double{out[(size_t(k) * B + b) * 2]};
}
double LogVar(const std::vector<float>& out, int B, int k, int b) {
  return double{out[(size_t(k) * B + b) * 2 + 1]};
}

}  // namespace

void Ben::UpdateTargets(core::ThreadPool& pool, const SampledBatch& /*batch*/,
                       core::PhaseTimer* timer) {
  core::PhaseTimer::Switch(timer, kPhasePolyak);
  actor_.UpdateTarget(pool, config_.tau);
  critics_.UpdateTargets(pool, config_.tau);
}

void Ben::ComputeTarget(core::ThreadPool& pool, const SampledBatch& batch,
                        core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int B = static_cast<int>(batch.batch_size), A = dims_.act_dim;
  const int G = config_.num_critics - 1;  // Gaussian members
  // 1. Target moments from the K−1 Gaussian target members.
  PhaseTimer::Switch(timer, kPhaseTarget);
  kernels::FillStandardNormal({dims_.seed, core::StreamPurpose::kTargetNoise, 0},
                              static_cast<uint64_t>(update_index_), B, A,
                              {eps_.data(), size_t(B) * A}, &pool);
  if (config_.target_policy == BenTargetPolicy::kTargetActor) {
    actor_.ForwardTarget(pool, batch.next_obs_view());
  } else {
    actor_.Forward(pool, batch.next_obs_view());
  }
  NoisyActions(eps_.data(), B, next_action_.data(), nullptr);
  critics_.TargetQ(pool, batch.next_obs_view(), {next_action_.data(), B, A}, out_next_.data());
  const double g2 = config_.gamma * config_.gamma;
  double y_sum = 0, v_sum = 0;
  for (int b = 0; b < B; ++b) {
    double mean = 0, second = 0, aleatoric = 0;
    for (int k = 0; k < G; ++k) {
      const double m = Mu(out_next_, B, k, b);
      mean += m;
      second += m * m;
      aleatoric += std::clamp(std::exp(LogVar(out_next_, B, k, b)), kVarianceMin, kVarianceMax);
    }
    mean /= G;
    const double epistemic = second / G - mean * mean;
    aleatoric /= G;
    const double not_done = batch.terminated[b] ? 0.0 : 1.0;
    const double y_mu = batch.reward[b] + config_.gamma * not_done * mean;
    const double y_v =
        std::clamp(g2 * not_done * (epistemic + aleatoric), kTargetVarMin, kTargetVarMax);
    y_mu_[b] = static_cast<float>(y_mu);
    const double v = config_.target_variance == BenTargetVariance::kExpOfVariance
                         ? std::exp(y_v)
                         : y_v;
    v_y_[b] = static_cast<float>(std::clamp(v, kVarianceMin, kVarianceMax));
    y_sum += y_mu;
    v_sum += y_v;
  }
  last_.target_mean = y_sum / B;
  last_.target_variance = v_sum / B;
  // Masked-out rows never reach the KL: a non-finite target must not hide there.
  RequireFinite(last_.target_mean, "Bellman target", update_index_);
}

void Ben::StepCritics(core::ThreadPool& pool, const SampledBatch& batch, core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int B = static_cast<int>(batch.batch_size), K = config_.num_critics;
  const int G = K - 1;  // Gaussian members
  // 2. Masked KL of the Gaussian members + consistency of the deterministic one.
  PhaseTimer::Switch(timer, kPhaseCriticForward);
  critics_.ForwardForLoss(pool, batch.obs_view(), batch.action_view(), out_.data());
  PhaseTimer::Switch(timer, kPhaseCriticLoss);
  kernels::DrawBootstrapMask({{dims_.seed, core::StreamPurpose::kBootstrapMask, 0},
                              static_cast<uint64_t>(update_index_), config_.bootstrap_rate},
                             {mask_.data(), G, B});
  const double c = config_.kl_log_ratio == BenKlLogRatio::kHalf ? 0.5 : 1.0;
  const double kl_scale = 1.0 / (double(G) * B);
  double kl = 0, consistency = 0, q_sum = 0;
  std::fill(d_out_.begin(), d_out_.end(), 0.0f);
  for (int b = 0; b < B; ++b) {
    const double v_y = v_y_[b];
    double mean_all = 0;
    for (int k = 0; k < K; ++k) mean_all += Mu(out_, B, k, b);
    mean_all /= K;
    for (int k = 0; k < G; ++k) {
      if (!mask_[size_t(k) * B + b]) continue;
      const double e = std::exp(LogVar(out_, B, k, b));
      const double v_q = std::clamp(e, kVarianceMin, kVarianceMax);
      const double d = double{y_mu_[b]} - Mu(out_, B, k, b);
      kl += c * (std::log(v_q) - std::log(v_y)) + (v_y + d * d) / (2 * v_q) - 0.5;
      float* grad = &d_out_[(size_t(k) * B + b) * 2];
      grad[0] = static_cast<float>(kl_scale * (-d / v_q));
      const double d_vq = c / v_q - (v_y + d * d) / (2 * v_q * v_q);
      const bool inside = e >= kVarianceMin && e <= kVarianceMax;  // torch.clamp's gradient
      grad[1] = static_cast<float>(inside ? kl_scale * d_vq * e : 0.0);
    }
    const double det = Mu(out_, B, G, b);
    consistency += (mean_all - det) * (mean_all - det);
    d_out_[(size_t(G) * B + b) * 2] = static_cast<float>(-2.0 * (mean_all - det) / B);
    q_sum += det;
  }
  last_.kl_loss = kl * kl_scale;
  last_.consistency_loss = consistency / B;
  last_.critic_loss = last_.kl_loss + last_.consistency_loss;
  last_.q_mean = q_sum / B;
  BackpropagateAndStepCritics(pool, critics_, last_.critic_loss, d_out_.data(), update_index_,
                              timer);
}

void Ben::StepActor(core::ThreadPool& pool, const SampledBatch& batch, core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int B = static_cast<int>(batch.batch_size), A = dims_.act_dim;
  const int G = config_.num_critics - 1;  // the deterministic member's index
  // 3. Actor through the deterministic member at the noisy action.
  PhaseTimer::Switch(timer, kPhaseActor);
  kernels::FillStandardNormal({dims_.seed, core::StreamPurpose::kActorNoise, 0},
                              static_cast<uint64_t>(update_index_), B, A,
                              {eps_.data(), size_t(B) * A}, &pool);
  actor_.Forward(pool, batch.obs_view());
  actor_.SampleAllHeads(pool, nullptr, a_pi_.data(), nullptr);  // tanh(o), cached for Backward
  const float sigma = static_cast<float>(config_.exploration_noise);
  for (size_t i = 0; i < size_t(B) * A; ++i) {
    const float noisy = a_pi_[i] + sigma * eps_[i];
    keep_[i] = std::abs(noisy) <= kActionClamp;
    a_pi_[i] = std::clamp(noisy, -kActionClamp, kActionClamp);
  }
  const int det_member = G;
  critics_.PolicyQSubset(pool, batch.obs_view(), a_pi_.data(), &det_member, 1, q_pi_.data());
  double actor_loss = 0;
  for (int b = 0; b < B; ++b) {
    actor_loss -= q_pi_[size_t(b) * 2];
    dq_pi_[size_t(b) * 2] = static_cast<float>(-1.0 / B);
    dq_pi_[size_t(b) * 2 + 1] = 0.0f;
  }
  last_.actor_loss = actor_loss / B;
  RequireFinite(last_.actor_loss, "actor loss", update_index_);
  critics_.PolicyActionGrad(pool, dq_pi_.data(), d_a_.data());
  for (size_t i = 0; i < size_t(B) * A; ++i) d_a_[i] = keep_[i] ? d_a_[i] : 0.0f;
  actor_.Backward(pool, d_a_.data(), nullptr);
  PhaseTimer::Switch(timer, kPhaseOptimizers);
  actor_.Step(pool);
}

void Ben::VisitState(StateVisit& v) {
  v.Part("critic", critics_).Part("actor", actor_).Here(noise_).Value("updates", update_index_);
}

ExportLayout Ben::Export() {
  ExportLayout layout{.algorithm = "ben", .obs_dim = dims_.obs_dim, .act_dim = dims_.act_dim};
  const kernels::EnsembleMlpShape& critic = critics_.mlp().shape();
  layout.networks = {{"actor", actor_.mlp().shape(), actor_.params(), false},
                     {"actor_target", actor_.mlp().shape(), actor_.target_params(), false, true},
                     {"critic", critic, critics_.params()},
                     {"critic_target", critic, critics_.target_params(), true, true}};
  layout.metadata = {{"num_critics", std::to_string(config_.num_critics)}};
  return layout;
}

std::vector<GemmPass> Ben::UpdateGemms() const {
  const kernels::EnsembleMlpShape& critic = critics_.mlp().shape();
  return ActorCriticGemms(actor_.mlp().shape(), critic, critic, kernels::SubsetShape(critic, 1),
                          dims_.batch_size, dims_.act_dim);
}

}  // namespace pbac::agents
