// The export / import of an agent's networks (any algorithm: Agent::Export lists them) as
// safetensors files (modelio/safetensors_file.h: the format, its checks and checksums).
//
//   modelio::ExportAgent(agent, "policy.safetensors", {{"env_id", "hopper"}});
//   modelio::ImportAgent(fresh_agent, "policy.safetensors");   // same config and dimensions
//
//   # PyTorch
//   from safetensors.torch import load_file
//   tensors = load_file("policy.safetensors")          # {"actor.0.weight": Tensor, ...}
//
// ---------------------------------------------------------------------------------------------
// Agent export: tensor names and the PyTorch topology (one tensor per nn.Linear, 1:1).
// Every network of Agent::Export is written as <name>.{l}.weight / .bias (a single network) or
// <name>.{k}.{l}.weight / .bias (member k of an ensemble), every array as <name>. PBAC's, in
// full (the other algorithms' headers list theirs):
//
// Tensors (all F32; l = index of the Linear layer, 0 .. num_layers-1, not an nn.Sequential
// index; k = critic, 0 .. num_critics-1):
//   actor.{l}.weight               [out_l, in_l]  (nn.Linear.weight layout, row-major)
//   actor.{l}.bias                 [out_l]
//   critic.{k}.{l}.weight          [out_l, in_l]  online critic k
//   critic.{k}.{l}.bias            [out_l]
//   critic_target.{k}.{l}.weight   [out_l, in_l]  target (Polyak) critic k
//   critic_target.{k}.{l}.bias     [out_l]
//   log_alpha                      [1]            entropy temperature α = exp(log_alpha)
// in_0 = obs_dim for the actor and obs_dim + act_dim for critics (input = concat(obs, action),
// obs first); hidden out_l = hidden_dim; in_l = m·hidden_dim for l >= 1 (m = 2 for CReLU, 1 for
// ReLU). Last layer: critics out = 1; actor out = K·2A for soft heads (unit h·2A + j is μ_hj for
// j < A and log σ_h(j−A) for A <= j < 2A, i.e. out.view(B, K, 2, A) gives [:, h, 0] = μ_h and
// [:, h, 1] = log σ_h) and K·A for deterministic heads (unit h·A + j); K = num_critics heads.
//
// Every network (num_layers = D):
//   D = 1: Linear(in -> out)
//   D >= 2: Linear(in -> W), then D-1 times [LayerNorm(W, eps=1e-5, elementwise_affine=False)
//           if layer_norm] -> act -> Linear(m·W -> W, or -> out for the last)
//   act = CReLU(x) = torch.cat([relu(x), relu(-x)], dim=-1) ("crelu"), or ReLU ("relu").
// Heads: soft: log σ = clamp(log σ, -18, 4.6), a = tanh(μ + exp(log σ) ε); the deterministic
// action of head h is tanh(μ_h). Deterministic ("det", PAC): a_h = clamp(tanh(o_h), ±0.9999).
// The evaluation action (metadata eval_action) is the mean over heads: "mean_of_head_means"
// averages the deterministic head actions; "mean_of_one_sample_per_head" one sample per head;
// "mean_of_head_eval_actions" per head the mean of 100 samples.
//
//   class CReLU(torch.nn.Module):
//       def forward(self, x): return torch.cat([torch.relu(x), torch.relu(-x)], dim=-1)
//   def mlp(t, prefix, D, layer_norm, crelu):       # rebuild one network from the tensors
//       mods = []
//       for l in range(D):
//           w = t[f"{prefix}.{l}.weight"]
//           lin = torch.nn.Linear(w.shape[1], w.shape[0])
//           lin.load_state_dict({"weight": w, "bias": t[f"{prefix}.{l}.bias"]})
//           mods.append(lin)
//           if l < D - 1:
//               if layer_norm:
//                   mods.append(torch.nn.LayerNorm(w.shape[0], eps=1e-5,
//                                                  elementwise_affine=False))
//               mods.append(CReLU() if crelu else torch.nn.ReLU())
//       return torch.nn.Sequential(*mods)
//   actor = mlp(t, "actor", D_actor, ...); critic_k = mlp(t, f"critic.{k}", D_critic, ...)
//
// Metadata (string values; written by ExportAgent, checked by ImportAgent except the
// informational ones): format_version "pbac-safetensors-1", algorithm ("pbac", "sac", ...),
// obs_dim, act_dim, for every network that is not a target copy <name>_hidden_dim,
// <name>_num_layers, <name>_activation ("crelu" | "relu"), <name>_layer_norm ("true" |
// "false"), then the algorithm's own keys (PBAC: num_critics, actor_kind "soft" | "det"; and
// eval_action, informational). The caller's extra metadata (env id, step, ...) is stored
// alongside and ignored on import.
// The export holds the networks and α only: no Adam moments, RNG state, replay buffer or update
// count, so it is a policy / weights file, not a training checkpoint.
#pragma once

#include <filesystem>

#include "agents/agent.h"
#include "modelio/safetensors_file.h"

namespace pbac::modelio {

inline constexpr const char* kPbacSafetensorsFormat = "pbac-safetensors-1";

// Writes the agent's networks and arrays (Agent::Export) with the names and metadata above,
// plus `metadata` (whose keys must not be the reserved ones: kUsage). Throws kIo on write
// failure.
void ExportAgent(agents::Agent& agent, const std::filesystem::path& path,
                 const SafetensorsMetadata& metadata = {});

// Loads an ExportAgent file into `agent`, which must have been built with the same algorithm,
// dimensions and network settings. Throws core::Error(kInputData) "<path>: ..." naming the
// first metadata key, tensor or shape that differs, a missing or unexpected tensor, a damaged
// or malformed file, and kNumerical naming the tensor and element of a non-finite weight; the
// agent is unchanged when it throws. A file without checksums is loaded with a warning.
// Optimizer state is left as it is.
void ImportAgent(agents::Agent& agent, const std::filesystem::path& path);

}  // namespace pbac::modelio
