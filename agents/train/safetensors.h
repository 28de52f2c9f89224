// safetensors files (https://github.com/huggingface/safetensors): a strict minimal writer and
// reader, and the export / import of an agent's networks (any algorithm: Agent::Export lists
// them).
//
//   train::ExportAgent(agent, "policy.safetensors", {{"env_id", "hopper"}});
//   train::ImportAgent(fresh_agent, "policy.safetensors");   // same config and dimensions
//
//   # PyTorch
//   from safetensors.torch import load_file
//   tensors = load_file("policy.safetensors")          # {"actor.0.weight": Tensor, ...}
//
// File format: an 8-byte little-endian uint64 N, then N bytes of UTF-8 JSON
//   {"__metadata__": {"key": "value", ...},
//    "<name>": {"dtype": "F32", "shape": [d0, d1, ...], "data_offsets": [begin, end]}, ...}
// (padded with spaces so the data starts 8-byte aligned), then the data section: each tensor's
// elements row-major, little-endian, at [begin, end) relative to the start of the data section.
// The writer stores tensors contiguously in the order given.
//
// The reader is strict and refuses, with core::Error(kInputData) and the one-line message
// "<path>: <problem>": a missing, unreadable or non-regular file; a file shorter than 8 bytes; a
// header length larger than the rest of the file (checked before anything is allocated) or than
// 100 MB; a header that is not a JSON object (invalid JSON or UTF-8, duplicate keys); a tensor
// entry that is not exactly {dtype, shape, data_offsets}; an unknown dtype; a shape that is not
// an array of integers >= 0; data offsets that are not [begin <= end], lie outside the data
// section, or disagree with shape x element size; tensors that overlap, leave gaps, or do not
// cover the whole data section; __metadata__ values that are not strings. The typed accessor
// refuses missing tensors, other dtypes and shapes other than the caller's.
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

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "agents/agent.h"

namespace pbac::train {

using SafetensorsMetadata = std::map<std::string, std::string>;

inline constexpr const char* kPbacSafetensorsFormat = "pbac-safetensors-1";

// One F32 tensor to write; `values` (product of shape floats, row-major) is borrowed.
struct SafetensorsF32 {
  std::string name;
  std::vector<int64_t> shape;
  std::span<const float> values;
};

// Writes `path` atomically: `path`.tmp is written, fsync'ed and renamed over `path` (the folder
// is fsync'ed too). Throws core::Error(kIo) naming the path on any failure, leaving no .tmp
// behind. Names must be unique, non-empty and not "__metadata__"; metadata and names valid
// UTF-8 (kUsage otherwise).
void WriteSafetensors(const std::filesystem::path& path, std::span<const SafetensorsF32> tensors,
                      const SafetensorsMetadata& metadata = {});

struct SafetensorsTensorInfo {
  std::string dtype;            // "F32", "F16", "BF16", "I64", ... (the standard names)
  std::vector<int64_t> shape;
  uint64_t begin = 0, end = 0;  // byte range in the data section
};

// A validated safetensors file held in memory (see the refusals above).
class SafetensorsFile {
 public:
  static SafetensorsFile Read(const std::filesystem::path& path);

  const std::filesystem::path& path() const { return path_; }
  const SafetensorsMetadata& metadata() const { return metadata_; }
  // Tensor names in data order.
  const std::vector<std::string>& names() const { return names_; }
  // Null when there is no such tensor.
  const SafetensorsTensorInfo* Find(std::string_view name) const;

  // Copies F32 tensor `name` into `out` (out.size() = product of shape). Throws
  // core::Error(kInputData) "<path>: ..." when the tensor is missing, not F32, or of another
  // shape than `shape`.
  void ReadF32(std::string_view name, std::span<const int64_t> shape, std::span<float> out) const;

 private:
  std::filesystem::path path_;
  SafetensorsMetadata metadata_;
  std::vector<std::string> names_;
  std::map<std::string, SafetensorsTensorInfo, std::less<>> tensors_;
  std::vector<std::byte> data_;
};

// Writes the agent's networks and arrays (Agent::Export) with the names and metadata above,
// plus `metadata` (whose keys must not be the reserved ones: kUsage). Throws kIo on write
// failure.
void ExportAgent(agents::Agent& agent, const std::filesystem::path& path,
                 const SafetensorsMetadata& metadata = {});

// Loads an ExportAgent file into `agent`, which must have been built with the same algorithm,
// dimensions and network settings. Throws core::Error(kInputData) "<path>: ..." naming the
// first metadata key, tensor or shape that differs, a missing or unexpected tensor, or a
// malformed file; the agent is unchanged when it throws. Optimizer state is left as it is.
void ImportAgent(agents::Agent& agent, const std::filesystem::path& path);

}  // namespace pbac::train
