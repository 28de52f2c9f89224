// The interface every algorithm implements (PBAC and the baselines), and the configuration side
// the registry (agents/registry.h) builds agents from.
//
//   std::unique_ptr<agents::AgentConfig> config = agents::MakeAgentConfig("sac");
//   core::Settings settings;  config->Register(settings);   // its model.* keys
//   std::unique_ptr<agents::Agent> agent = config->Make({.obs_dim = 3, .act_dim = 1});
//   agent->Act(pool, obs, episode_start, actions);          // training actions, per env
//   for (const agents::Metric& m : agent->Update(pool, batch)) ...;   // one gradient step
//   agent->BeginEvaluation(e);  agent->ActEval(pool, eval_obs, eval_actions);
//
// Contracts every algorithm keeps:
// - Determinism: the same config, dims and seed, and the same calls, give byte-identical
//   actions, metrics and state, whatever the thread count of the pool. Update noise is addressed
//   by the update index (core::RandomBlock), acting noise comes from per-env streams.
// - Update throws core::Error(kNumerical) naming the gradient step when a loss or α is not
//   finite; nothing is half-applied that a checkpoint written before it would not restore.
// - SaveState/LoadState capture everything Act, ActEval and Update change, so an agent loaded
//   into one built from the same config, dims and seed continues exactly as the saved one.
// - Phases: Update times itself with agents::kUpdatePhaseNames through an optional timer; the
//   numbers are the same with or without one.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "agents/network_config.h"
#include "agents/replay_buffer.h"
#include "agents/state_io.h"
#include "agents/update_phases.h"
#include "core/checkpoint_file.h"
#include "core/parallel.h"
#include "core/phase_timer.h"
#include "core/settings.h"
#include "core/tensor_view.h"
#include "kernels/ensemble_mlp.h"

namespace pbac::agents {

class CriticEnsemble;
class MultiHeadActor;

struct AgentDims {
  int obs_dim = 1;
  int act_dim = 1;
  int num_envs = 1;        // rows of every Act call
  int max_eval_batch = 1;  // most rows of an ActEval call
  int batch_size = 256;    // rows of every Update batch (training.batch_size)
  uint64_t seed = 1;
};

// core::Error(kUsage) naming env.num_envs or training.batch_size unless each is at least 1.
void RequireValidDims(const AgentDims& dims);

// One scalar of an update, written to metrics.jsonl as "losses/<name>".
struct Metric {
  const char* name;
  double value;
};

// The parameters an export (safetensors, modelio/agent_export.h) holds, as views into the
// agent: networks tensor by tensor in PyTorch's nn.Linear layout, plain arrays (log α), and the
// metadata that must match on import (dims, topology, switches that change the parameters'
// meaning) or that only informs (the evaluation action).
struct ExportedNetwork {
  std::string name;  // "actor", "critic", "critic_target", ...
  kernels::EnsembleMlpShape shape;
  std::span<float> params;
  // Tensor names: "<name>.<member>.<layer>.weight" when true, "<name>.<layer>.weight" for a
  // single network.
  bool member_names = true;
  bool is_target = false;  // a Polyak copy: its topology metadata is the online network's
};
struct ExportedArray {
  std::string name;
  std::span<float> values;
};
struct ExportLayout {
  std::string algorithm;  // the registry name
  int obs_dim = 0, act_dim = 0;
  std::vector<ExportedNetwork> networks;
  std::vector<ExportedArray> arrays;
  std::vector<std::pair<std::string, std::string>> metadata;       // checked on import
  std::vector<std::pair<std::string, std::string>> informational;  // not checked
};

// One pass of matrix products of an update, for the GEMM-only floor pbac-bench compares the
// update with (bench/update_floor.h): the same shapes and row counts, nothing else.
struct GemmPass {
  enum Kind { kForward, kBackwardParams, kBackwardToInput };
  UpdatePhase phase;
  kernels::EnsembleMlpShape shape;
  int rows;
  Kind kind;
  int input_grad_cols = 0;  // kBackwardToInput: the gradient's columns (the action)
  int every = 1;            // the pass runs in updates u with u % every == 0 (policy_delay)
};

class Agent {
 public:
  virtual ~Agent() = default;

  // Training action for every env: obs [N x S] -> actions [N x A] in [-1, 1]; episode_start[i]
  // marks the first action of a new episode in env i.
  virtual void Act(core::ThreadPool& pool, core::MatrixView<const float> obs,
                   std::span<const uint8_t> episode_start, core::MatrixView<float> actions) = 0;
  // Starts evaluation number `evaluation`: the evaluation noise (if any) is keyed by it alone.
  virtual void BeginEvaluation(uint64_t evaluation) = 0;
  // Evaluation action for up to max_eval_batch rows.
  virtual void ActEval(core::ThreadPool& pool, core::MatrixView<const float> obs,
                       core::MatrixView<float> actions) = 0;
  // One update on a replay batch of batch_size() rows; the metrics stay valid until the next.
  virtual std::span<const Metric> Update(core::ThreadPool& pool, const SampledBatch& batch,
                                         core::PhaseTimer* timer = nullptr) = 0;
  // The names Update reports, in its order (known before the first update: run-file schema).
  virtual std::vector<std::string> MetricNames() const = 0;
  virtual int batch_size() const = 0;
  virtual int64_t num_updates() const = 0;

  // Bytes of masks each stored transition carries (SUNRISE's per-member bootstrap masks, drawn
  // once at insertion and kept in the replay buffer); 0 for most algorithms.
  virtual int insertion_mask_width() const { return 0; }
  // Draws the masks [rows x insertion_mask_width()] of `rows` new transitions (every
  // transition of an env step, stored or not, so the draws do not depend on physics faults).
  virtual void DrawInsertionMasks(int /*rows*/, std::span<uint8_t> /*masks*/) {}

  // Checkpoint sections under `prefix`: one VisitState pass that writes, or one that reads.
  void SaveState(core::CheckpointWriter& w, std::string_view prefix) const;
  void LoadState(const core::CheckpointReader& r, std::string_view prefix);

  virtual ExportLayout Export() = 0;
  virtual std::vector<GemmPass> UpdateGemms() const = 0;

  // The online critics and the actor, for what reads the networks between updates (the
  // exploration diagnostics, agents/ensemble_spread.h; tests).
  virtual CriticEnsemble& critics() = 0;
  virtual MultiHeadActor& actor() = 0;

 protected:
  // Everything SaveState/LoadState capture, each part named once, in one order, through `v`
  // (which writes it or reads it back). After a read, the algorithm rebuilds what it derives
  // from its state (v.loading()). A write changes nothing.
  virtual void VisitState(StateVisit& v) = 0;
};

// What an algorithm asks of the training loop by default (set before the training.* keys are
// registered, so --help-keys shows them and a flag or file still wins).
struct TrainingDefaults {
  double updates_per_step = 1.0;
};

// The type-erased configuration of one algorithm: its own struct, its model.* keys, and the
// factory of its agent.
class AgentConfig {
 public:
  virtual ~AgentConfig() = default;
  virtual std::string_view algorithm() const = 0;
  // The algorithm's keys (model.*, and training.gamma / tau bound to its fields).
  virtual void Register(core::Settings& settings) = 0;
  virtual void Validate() const = 0;  // core::Error(kUsage) naming the key
  virtual TrainingDefaults training_defaults() const { return {}; }
  virtual std::unique_ptr<Agent> Make(const AgentDims& dims) const = 0;
  // About the bytes Make(dims) allocates (networks, targets, gradients, optimizer state,
  // workspaces, per-update vectors), computed without allocating: the run checks it against
  // the machine's memory before it starts. Exact for the networks, a bound for the rest.
  virtual int64_t BytesNeeded(const AgentDims& dims) const = 0;
  virtual std::unique_ptr<AgentConfig> Clone() const = 0;
};

// The AgentConfig of an algorithm whose file provides `Config` (with Validate()),
// `void RegisterSettings(core::Settings&, Config&)` (found by argument-dependent lookup),
// optionally `TrainingDefaults DefaultsFor(const Config&)`, and `AgentT(const Config&,
// const AgentDims&)` with `static int64_t AgentT::BytesNeeded(const Config&, const AgentDims&)`.
template <typename Config, typename AgentT>
class AgentConfigOf final : public AgentConfig {
 public:
  Config config;

  explicit AgentConfigOf(std::string_view name, Config c = {}) : config(std::move(c)), name_(name) {}
  std::string_view algorithm() const override { return name_; }
  void Register(core::Settings& settings) override { RegisterSettings(settings, config); }
  void Validate() const override { config.Validate(); }
  TrainingDefaults training_defaults() const override {
    if constexpr (requires { DefaultsFor(config); }) {
      return DefaultsFor(config);
    } else {
      return {};
    }
  }
  std::unique_ptr<Agent> Make(const AgentDims& dims) const override {
    return std::make_unique<AgentT>(config, dims);  // the agent validates its config
  }
  int64_t BytesNeeded(const AgentDims& dims) const override {
    return AgentT::BytesNeeded(config, dims);
  }
  std::unique_ptr<AgentConfig> Clone() const override {
    return std::make_unique<AgentConfigOf>(*this);
  }

 private:
  std::string_view name_;
};

std::vector<std::string> NamesOf(std::span<const Metric> metrics);


}  // namespace pbac::agents
