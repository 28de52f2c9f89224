// What the algorithm files share besides the Agent interface: the keys of the parts every
// actor-critic has, the streams its networks are drawn from, and the shape checks of
// acting. Each algorithm's config struct keeps its own fields (gamma, tau, actor_lr, critic_lr,
// actor_network, critic_network and, where it has one, target_init); the templates below read
// them by name. The batch size is the trainer's (training.batch_size): AgentDims::batch_size.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "agents/agent.h"
#include "agents/critic_ensemble.h"
#include "agents/head_schedule.h"
#include "agents/multi_head_actor.h"
#include "core/config.h"
#include "core/settings.h"
#include "core/tensor_view.h"

namespace pbac::agents {

// core::Error(kNumerical) "diverged at gradient step <update>: <what> = <value>" unless finite.
void RequireFinite(double value, const char* what, int64_t update);

// Keys every algorithm has, bound to its fields (shared so that names, ranges and help agree).
void RegisterLearningKeys(core::Settings& s, double* gamma, double* tau);
// model.<prefix>_hidden_dim / _num_layers / _activation / _layer_norm.
void RegisterNetworkKeys(core::Settings& s, const std::string& prefix, NetworkConfig& network);
void RegisterTargetInitKey(core::Settings& s, TargetInit* target_init, const char* help);

// Keys several algorithms have, each named here once; the algorithm gives its own help and, from
// the returned builder, its own range (PBAC needs K >= 2, SAC 1 critic suffices).
core::IntSetting AddNumCriticsKey(core::Settings& s, int* num_critics, std::string help);
core::NumberSetting AddBootstrapRateKey(core::Settings& s, double* bootstrap_rate);  // κ
core::IntSetting AddPolicyDelayKey(core::Settings& s, int* policy_delay, std::string help);
core::NumberSetting AddExplorationNoiseKey(core::Settings& s, double* sigma, std::string help);
// model.posterior_sampling_rate and model.head_resample (HeadSchedule's two settings).
void RegisterHeadScheduleKeys(core::Settings& s, int* posterior_sampling_rate,
                              HeadResample* head_resample, const char* head_resample_note = "");
// model.eval_action, whose names each algorithm defines.
template <typename E>
void AddEvalActionKey(core::Settings& s, E* eval_action,
                      std::vector<std::pair<std::string, E>> names, std::string help) {
  s.AddEnum("model.eval_action", eval_action, std::move(names), std::move(help));
}
// model.target_policy: which actor feeds the Bellman target, named by each algorithm.
template <typename E>
void AddTargetPolicyKey(core::Settings& s, E* target_policy,
                        std::vector<std::pair<std::string, E>> names, std::string help) {
  s.AddEnum("model.target_policy", target_policy, std::move(names), std::move(help));
}

// training.gamma / tau, model.actor_lr / critic_lr, both networks and (if the
// config has one) model.target_init.
template <typename Config>
void RegisterActorCriticKeys(core::Settings& s, Config& c, const char* target_init_help = "") {
  RegisterLearningKeys(s, &c.gamma, &c.tau);
  s.AddDouble("model.actor_lr", &c.actor_lr, "actor Adam learning rate").Above(0);
  s.AddDouble("model.critic_lr", &c.critic_lr, "critic Adam learning rate").Above(0);
  RegisterNetworkKeys(s, "model.actor", c.actor_network);
  RegisterNetworkKeys(s, "model.critic", c.critic_network);
  if constexpr (requires { c.target_init; }) {
    RegisterTargetInitKey(s, &c.target_init, target_init_help);
  }
}

// The learned temperature's keys of the soft actors: model.alpha_lr, init_alpha, target_entropy
// and (if the config has it) learn_alpha.
template <typename Config>
void RegisterEntropyKeys(core::Settings& s, Config& c) {
  s.AddDouble("model.alpha_lr", &c.alpha_lr, "log α Adam learning rate").Above(0);
  s.AddDouble("model.init_alpha", &c.init_alpha, "initial entropy temperature α").Above(0);
  if constexpr (requires { c.learn_alpha; }) {
    s.AddBool("model.learn_alpha", &c.learn_alpha, "learn α towards the target entropy");
  }
  s.AddOptionalDouble("model.target_entropy", &c.target_entropy,
                      "target entropy (default −act_dim)");
}

// Every algorithm draws its critics from (seed, kParameterInit, 0) and its actor from
// (seed, kParameterInit, 1) (further networks: 2, 3, ...), so that two algorithms with the
// same networks start from the same parameters.
CriticEnsemble MakeCritics(const CriticEnsembleConfig& config, const AgentDims& dims,
                           int max_batch);
MultiHeadActor MakeActor(const ActorConfig& config, const AgentDims& dims, int max_batch);
// Rows an actor serves: updates (batch), acting (num_envs), evaluation (max_eval_batch).
int ActorRows(const AgentDims& dims);
// Agent::BytesNeeded of an agent built from one critic ensemble (MakeCritics with critic_rows)
// and one actor (MakeActor with actor_rows): theirs, exact, plus a bound on the agent's own
// vectors (targets, losses, per-head actions and their gradients: a dozen or so arrays of at most
// critics x rows x (act_dim + 1) floats).
int64_t CriticActorAgentBytes(const CriticEnsembleConfig& critics, int critic_rows,
                              const ActorConfig& actor, int actor_rows, const AgentDims& dims);

// Act's and ActEval's contracts (PBAC_CHECK: a caller bug).
void CheckActShapes(const AgentDims& dims, core::MatrixView<const float> obs,
                    std::span<const uint8_t> episode_start, core::MatrixView<float> actions);
void CheckEvalShapes(const AgentDims& dims, core::MatrixView<const float> obs,
                     core::MatrixView<float> actions);
// The update batch fits (B, obs and action widths, insertion masks).
void CheckBatch(const AgentDims& dims, int mask_width, const SampledBatch& batch);

// The GEMM passes of an actor-critic update (Agent::UpdateGemms): target: the actor at s' and
// `target_critics`; critic_forward / critic_backward: `critics` at (s, a) and their parameter
// gradients; actor, every `actor_every`-th update: the actor at s, `policy_critics` at its
// actions, their action gradient (act_dim columns) and the actor's parameter gradients.
std::vector<GemmPass> ActorCriticGemms(const kernels::EnsembleMlpShape& actor,
                                       const kernels::EnsembleMlpShape& target_critics,
                                       const kernels::EnsembleMlpShape& critics,
                                       const kernels::EnsembleMlpShape& policy_critics,
                                       int batch_size, int act_dim, int actor_every = 1);

// Σ_k (1/B) Σ_b (q_kb − y_b)² over K critics of the same per-sample target y [B]; dq = its
// gradient [K x B]; q_mean = mean of q. The critic loss of SAC, REDQ, DRND and TD3.
double SummedCriticMse(std::span<const float> q, std::span<const float> y, int num_critics,
                       float* dq, double* q_mean);

// How every critic step ends: `loss` checked (RequireFinite), dL/dq = dq backpropagated through
// the critics' last ForwardForLoss, one Adam step, each in its phase.
void BackpropagateAndStepCritics(core::ThreadPool& pool, CriticEnsemble& critics, double loss,
                                 const float* dq, int64_t update_index, core::PhaseTimer* timer);

// The critic step of SAC, REDQ, DRND and TD3 on the batch's (s, a) against the target y [B]:
// forward, SummedCriticMse, backward and Adam, each in its phase. q and dq are [N x B] scratch.
// Returns the loss, after RequireFinite.
double StepCriticsOnMse(core::ThreadPool& pool, CriticEnsemble& critics,
                        const SampledBatch& batch, std::span<const float> y, float* q, float* dq,
                        double* q_mean, int64_t update_index, core::PhaseTimer* timer);

}  // namespace pbac::agents
