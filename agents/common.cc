#include "agents/common.h"

#include "core/error.h"

namespace pbac::agents {

void RequireFinite(double value, const char* what, int64_t update) {
  if (!std::isfinite(value)) {
    core::Fail(core::ErrorKind::kNumerical, "diverged at gradient step {}: {} = {}", update, what,
               value);
  }
}

void RegisterLearningKeys(core::Settings& s, double* gamma, double* tau) {
  s.AddDouble("training.gamma", gamma, "discount").Min(0).Below(1);
  s.AddDouble("training.tau", tau, "Polyak rate of the target networks").Above(0).Max(1);
}

void RegisterNetworkKeys(core::Settings& s, const std::string& prefix, NetworkConfig& network) {
  s.AddInt(prefix + "_hidden_dim", &network.hidden_dim, "hidden width").Range(1, 65536);
  s.AddInt(prefix + "_num_layers", &network.num_layers, "Linear layers").Range(1, 64);
  s.AddEnum(prefix + "_activation", &network.activation,
            {{"crelu", kernels::Activation::kCrelu}, {"relu", kernels::Activation::kRelu}},
            "hidden activation");
  s.AddBool(prefix + "_layer_norm", &network.layer_norm,
            "LayerNorm (no affine) before activations");
}

void RegisterTargetInitKey(core::Settings& s, TargetInit* target_init, const char* help) {
  s.AddEnum("model.target_init", target_init,
            {{"copy", TargetInit::kCopy}, {"independent", TargetInit::kIndependent}},
            std::string("target critics start as copies or independent nets") + help);
}

core::IntSetting AddNumCriticsKey(core::Settings& s, int* num_critics, std::string help) {
  return s.AddInt("model.num_critics", num_critics, std::move(help));
}

core::NumberSetting AddBootstrapRateKey(core::Settings& s, double* bootstrap_rate) {
  return s.AddDouble("model.bootstrap_rate", bootstrap_rate, "κ: mask-out probability");
}

core::IntSetting AddPolicyDelayKey(core::Settings& s, int* policy_delay, std::string help) {
  return s.AddInt("model.policy_delay", policy_delay, std::move(help));
}

core::NumberSetting AddExplorationNoiseKey(core::Settings& s, double* sigma, std::string help) {
  return s.AddDouble("model.exploration_noise", sigma, std::move(help));
}

void RegisterHeadScheduleKeys(core::Settings& s, int* posterior_sampling_rate,
                              HeadResample* head_resample, const char* head_resample_note) {
  s.AddInt("model.posterior_sampling_rate", posterior_sampling_rate,
           "policy steps between head resamples")
      .Min(1);
  s.AddEnum("model.head_resample", head_resample,
            {{"psr_and_episode", HeadResample::kPsrAndEpisode},
             {"every_call", HeadResample::kEveryCall}},
            std::string("when the acting head is resampled") + head_resample_note);
}

CriticEnsemble MakeCritics(const CriticEnsembleConfig& config, const AgentDims& dims,
                           int max_batch) {
  core::RngStream init(dims.seed, core::StreamPurpose::kParameterInit, 0);
  return CriticEnsemble(config, dims.obs_dim, dims.act_dim, max_batch, init);
}

MultiHeadActor MakeActor(const ActorConfig& config, const AgentDims& dims, int max_batch) {
  core::RngStream init(dims.seed, core::StreamPurpose::kParameterInit, 1);
  return MultiHeadActor(config, dims.obs_dim, dims.act_dim, max_batch, init);
}

int ActorRows(const AgentDims& dims) {
  return std::max({dims.batch_size, dims.num_envs, dims.max_eval_batch});
}

int64_t CriticActorAgentBytes(const CriticEnsembleConfig& critics, int critic_rows,
                              const ActorConfig& actor, int actor_rows, const AgentDims& dims) {
  constexpr int64_t kScratchArrays = 16;
  const int64_t rows = std::max(critic_rows, actor_rows);
  return CriticEnsemble::BytesNeeded(critics, dims.obs_dim, dims.act_dim, critic_rows) +
         MultiHeadActor::BytesNeeded(actor, dims.obs_dim, dims.act_dim, actor_rows) +
         kScratchArrays * static_cast<int64_t>(sizeof(float)) * critics.num_critics * rows *
             (int64_t{dims.act_dim} + 1);
}

void CheckActShapes(const AgentDims& dims, core::MatrixView<const float> obs,
                    std::span<const uint8_t> episode_start, core::MatrixView<float> actions) {
  PBAC_CHECK(obs.rows == dims.num_envs && obs.cols == dims.obs_dim &&
                 actions.rows == dims.num_envs && actions.cols == dims.act_dim &&
                 episode_start.size() == static_cast<size_t>(dims.num_envs),
             "Act needs {} rows of {} observations and {} actions", dims.num_envs, dims.obs_dim,
             dims.act_dim);
}

void CheckEvalShapes(const AgentDims& dims, core::MatrixView<const float> obs,
                     core::MatrixView<float> actions) {
  PBAC_CHECK(obs.rows >= 1 && obs.rows <= dims.max_eval_batch && obs.cols == dims.obs_dim &&
                 actions.rows == obs.rows && actions.cols == dims.act_dim,
             "ActEval takes up to {} rows of {} observations", dims.max_eval_batch, dims.obs_dim);
}

void CheckBatch(const AgentDims& dims, int mask_width, const SampledBatch& batch) {
  PBAC_CHECK(batch.batch_size == dims.batch_size && batch.obs_dim == dims.obs_dim &&
                 batch.act_dim == dims.act_dim && batch.mask_width == mask_width,
             "replay batch {}x(obs {}, act {}, masks {}) does not fit the agent ({}x({}, {}, {}))",
             batch.batch_size, batch.obs_dim, batch.act_dim, batch.mask_width, dims.batch_size,
             dims.obs_dim, dims.act_dim, mask_width);
}

std::vector<GemmPass> ActorCriticGemms(const kernels::EnsembleMlpShape& actor,
                                       const kernels::EnsembleMlpShape& target_critics,
                                       const kernels::EnsembleMlpShape& critics,
                                       const kernels::EnsembleMlpShape& policy_critics,
                                       int batch_size, int act_dim, int actor_every) {
  const int B = batch_size, d = actor_every;
  using G = GemmPass;
  return {{kPhaseTarget, actor, B, G::kForward},
          {kPhaseTarget, target_critics, B, G::kForward},
          {kPhaseCriticForward, critics, B, G::kForward},
          {kPhaseCriticBackward, critics, B, G::kBackwardParams},
          {kPhaseActor, actor, B, G::kForward, 0, d},
          {kPhaseActor, policy_critics, B, G::kForward, 0, d},
          {kPhaseActor, policy_critics, B, G::kBackwardToInput, act_dim, d},
          {kPhaseActor, actor, B, G::kBackwardParams, 0, d}};
}

double SummedCriticMse(std::span<const float> q, std::span<const float> y, int num_critics,
                       float* dq, double* q_mean) {
  const size_t B = y.size();
  double loss = 0, q_sum = 0;
  for (int k = 0; k < num_critics; ++k) {
    for (size_t b = 0; b < B; ++b) {
      const double diff = double{q[k * B + b]} - y[b];
      loss += diff * diff;
      q_sum += q[k * B + b];
      dq[k * B + b] = static_cast<float>(2.0 * diff / static_cast<double>(B));
    }
  }
  *q_mean = q_sum / (static_cast<double>(num_critics) * static_cast<double>(B));
  return loss / static_cast<double>(B);
}

double StepCriticsOnMse(core::ThreadPool& pool, CriticEnsemble& critics,
                        const SampledBatch& batch, std::span<const float> y, float* q, float* dq,
                        double* q_mean, int64_t update_index, core::PhaseTimer* timer) {
  using core::PhaseTimer;
  const int N = critics.num_critics();
  PhaseTimer::Switch(timer, kPhaseCriticForward);
  critics.ForwardForLoss(pool, batch.obs_view(), batch.action_view(), q);
  PhaseTimer::Switch(timer, kPhaseCriticLoss);
  const double loss = SummedCriticMse({q, size_t(N) * y.size()}, y, N, dq, q_mean);
  BackpropagateAndStepCritics(pool, critics, loss, dq, update_index, timer);
  return loss;
}

void BackpropagateAndStepCritics(core::ThreadPool& pool, CriticEnsemble& critics, double loss,
                                 const float* dq, int64_t update_index, core::PhaseTimer* timer) {
  using core::PhaseTimer;
  RequireFinite(loss, "critic loss", update_index);
  PhaseTimer::Switch(timer, kPhaseCriticBackward);
  critics.Backward(pool, dq);
  PhaseTimer::Switch(timer, kPhaseOptimizers);
  critics.Step(pool);
}

}  // namespace pbac::agents
