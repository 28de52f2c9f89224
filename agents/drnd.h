// DRND, distributional random network distillation on SAC (algorithms.md §5), as the authors
// coded it (ObjectRL, ADR): the SAC engine (agents/sac.h) whose Bellman target is penalized by
// a novelty bonus.
//
// Bonus module: N = 10 frozen random target nets g_n and one trained predictor f, each
// MLP(S+A -> 32) with 4 Linear layers of width 256, relu, LayerNorm on (ObjectRL; off in ADR).
// Per (s, a), with μ = mean_n g_n and B2 = mean_n g_n² per output j:
//   fst = Σ_j (f_j − μ_j)²,  snd = (1/D) Σ_j sqrt(clip(|f_j² − μ_j²| / (B2_j − μ_j²), 1e-3, 1))
//   b = α_d·fst + (1 − α_d)·snd   (α_d = scale_factor = 0.9; a zero variance counts as ratio 1)
// computed without gradient. The target is SAC's with p_b = λ_c·b(s'_b, a'_b) subtracted
// (bonus_sign = penalty, the code; exploration adds it, the original online DRND's intrinsic
// reward). The actor loss's "+ mean b(s, ã)" term has no gradient in the authors' code, so it
// changes nothing but the reported loss: it is not computed (actor_loss is SAC's).
// After the critic-target Polyak step, the predictor takes one Adam step (lr 1e-4) on
// mean_{b,j} (f(s_b, a_b) − g_c(s_b, a_b))² with c ~ U{0..N−1} drawn per update from
// (seed, kMemberDraw, 1), one c for the whole batch.
// The target nets come from (seed, kParameterInit, 2) and never change: checkpoints do not
// store them (an agent built with the same config and seed has them).
//
// Export adds drnd_target.{n}.{l} and drnd_predictor.{l}.
#pragma once

#include <vector>

#include "agents/sac.h"
#include "kernels/ensemble_mlp.h"
#include "kernels/optimizers.h"

namespace pbac::agents {

enum class BonusSign { kPenalty, kExploration };

struct DrndConfig : SacConfig {
  DrndConfig() { algorithm = "drnd"; }
  int bonus_targets = 10;  // N
  int bonus_dim = 32;      // D
  NetworkConfig bonus_network = {.hidden_dim = 256, .num_layers = 4,
                                 .activation = kernels::Activation::kRelu, .layer_norm = true};
  double scale_factor = 0.9;  // α_d
  double bonus_coef = 1.0;    // λ_c
  double predictor_lr = 1e-4;
  BonusSign bonus_sign = BonusSign::kPenalty;

  void Validate() const;
};

void RegisterSettings(core::Settings& s, DrndConfig& c);

// The bonus of one (s, a): f [D], target n's output at g + n·member_stride [D].
double DrndBonus(const float* f, const float* g, int64_t member_stride, int num_targets, int dim,
                 double scale_factor);

class Drnd final : public Sac {
 public:
  Drnd(const DrndConfig& config, const AgentDims& dims);
  // SAC's bytes plus the bonus networks' (agent.h).
  static int64_t BytesNeeded(const DrndConfig& config, const AgentDims& dims);

  ExportLayout Export() override;
  std::vector<GemmPass> UpdateGemms() const override;

  double last_bonus_mean() const { return bonus_mean_; }
  double last_predictor_loss() const { return predictor_loss_; }
  int last_predictor_target() const { return predictor_target_; }
  std::span<const float> target_params() const { return target_params_; }
  std::span<const float> predictor_params() const { return predictor_params_; }

 private:
  void VisitState(StateVisit& v) override;
  bool has_target_penalty() const override { return true; }
  void TargetPenalty(core::ThreadPool& pool, core::MatrixView<const float> next_obs,
                     core::MatrixView<const float> next_action, float* penalty) override;
  void AuxiliaryUpdate(core::ThreadPool& pool, const SampledBatch& batch) override;
  void AppendMetrics(std::vector<Metric>& metrics) const override;
  // The bonus nets' inputs [s_b, a_b] (kernels::StateActionInput: no rows are built).
  kernels::EnsembleInput BonusInput(core::MatrixView<const float> obs,
                                    const float* actions) const;

  DrndConfig drnd_;
  kernels::EnsembleMlp targets_, predictor_, chosen_target_;
  std::vector<float> target_params_, predictor_params_, predictor_grads_, chosen_params_;
  kernels::AdamState predictor_adam_;
  kernels::EnsembleWorkspace targets_ws_, predictor_ws_, chosen_ws_;
  core::RngStream predictor_rng_;
  std::vector<float> g_, f_, d_f_;
  double bonus_mean_ = 0, predictor_loss_ = 0;
  int predictor_target_ = 0;
};

}  // namespace pbac::agents
