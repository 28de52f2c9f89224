#include "agents/drnd.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "agents/common.h"
#include "agents/state_io.h"
#include "core/config.h"
#include "core/error.h"

namespace pbac::agents {

void DrndConfig::Validate() const {
  SacConfig::Validate();  // its cross-key check (and its ranges)
  core::RequireRegisteredRanges(*this);
}

void RegisterSettings(core::Settings& s, DrndConfig& c) {
  RegisterSettings(s, static_cast<SacConfig&>(c));
  s.AddInt("model.bonus_targets", &c.bonus_targets, "N: frozen random target nets").Range(1, 1024);
  s.AddInt("model.bonus_dim", &c.bonus_dim, "outputs of the bonus nets").Range(1, 65536);
  RegisterNetworkKeys(s, "model.bonus", c.bonus_network);
  s.AddDouble("model.scale_factor", &c.scale_factor, "α_d: weight of the first bonus term")
      .Range(0, 1);
  s.AddDouble("model.bonus_coef", &c.bonus_coef, "λ_c: bonus weight in the target").Min(0);
  s.AddDouble("model.predictor_lr", &c.predictor_lr, "predictor Adam learning rate").Above(0);
  s.AddEnum("model.bonus_sign", &c.bonus_sign,
            {{"penalty", BonusSign::kPenalty}, {"exploration", BonusSign::kExploration}},
            "bonus subtracted in the target (the authors' code) or added (original DRND)");
}

double DrndBonus(const float* f, const float* g, int64_t member_stride, int num_targets, int dim,
                 double scale_factor) {
  double fst = 0, snd = 0;
  for (int j = 0; j < dim; ++j) {
    double mean = 0, second = 0;
    for (int n = 0; n < num_targets; ++n) {
      const double v = g[n * member_stride + j];
      mean += v;
      second += v * v;
    }
    mean /= num_targets;
    second /= num_targets;
    const double fj = f[j];
    fst += (fj - mean) * (fj - mean);
    const double variance = second - mean * mean;
    const double ratio = variance > 0 ? std::abs(fj * fj - mean * mean) / variance : 1.0;
    snd += std::sqrt(std::clamp(ratio, 1e-3, 1.0));
  }
  return scale_factor * fst + (1 - scale_factor) * snd / dim;
}

int64_t Drnd::BytesNeeded(const DrndConfig& config, const AgentDims& dims) {
  // Mirrors the constructor: N target nets; predictor with gradients and Adam state; the chosen
  // target; three workspaces; the bonus features.
  const kernels::EnsembleMlpShape targets =
      config.bonus_network.Shape(config.bonus_targets, dims.obs_dim + dims.act_dim, config.bonus_dim);
  const kernels::EnsembleMlpShape one = kernels::SubsetShape(targets, 1);
  const int64_t B = dims.batch_size, D = config.bonus_dim;
  const int64_t floats =
      targets.NumParams() + 5 * one.NumParams() + (config.bonus_targets + 2) * B * D;
  return Sac::BytesNeeded(config, dims) +
         kernels::EnsembleWorkspace::BytesNeeded(targets, dims.batch_size) +
         2 * kernels::EnsembleWorkspace::BytesNeeded(one, dims.batch_size) +
         static_cast<int64_t>(sizeof(float)) * floats;
}

Drnd::Drnd(const DrndConfig& config, const AgentDims& dims)
    : Sac((config.Validate(), config), dims),
      drnd_(config),
      targets_(config.bonus_network.Shape(config.bonus_targets, dims.obs_dim + dims.act_dim,
                                          config.bonus_dim)),
      predictor_(kernels::SubsetShape(targets_.shape(), 1)),
      chosen_target_(kernels::SubsetShape(targets_.shape(), 1)),
      target_params_(targets_.num_params()),
      predictor_params_(predictor_.num_params()),
      predictor_grads_(predictor_.num_params()),
      chosen_params_(chosen_target_.num_params()),
      predictor_adam_(kernels::MakeAdamState(predictor_.num_params())),
      targets_ws_(targets_, dims.batch_size),
      predictor_ws_(predictor_, dims.batch_size),
      chosen_ws_(chosen_target_, dims.batch_size),
      predictor_rng_(dims.seed, core::StreamPurpose::kMemberDraw, 1) {
  core::RngStream target_init(dims.seed, core::StreamPurpose::kParameterInit, 2);
  targets_.InitParameters(target_params_.data(), target_init);
  core::RngStream predictor_init(dims.seed, core::StreamPurpose::kParameterInit, 3);
  predictor_.InitParameters(predictor_params_.data(), predictor_init);
  const size_t B = dims.batch_size, D = config.bonus_dim;
  g_.resize(size_t(config.bonus_targets) * B * D);
  f_.resize(B * D);
  d_f_.resize(B * D);
  ListMetrics();
}

kernels::EnsembleInput Drnd::BonusInput(core::MatrixView<const float> obs,
                                        const float* actions) const {
  return kernels::StateActionInput(obs.data, dims_.obs_dim, actions,
                                   kernels::MemberRowLayout::Shared(dims_.act_dim),
                                   static_cast<int>(obs.rows));
}

void Drnd::TargetPenalty(core::ThreadPool& pool, core::MatrixView<const float> next_obs,
                         core::MatrixView<const float> next_action, float* penalty) {
  const int B = static_cast<int>(next_obs.rows), D = drnd_.bonus_dim;
  const kernels::EnsembleInput x = BonusInput(next_obs, next_action.data);
  targets_.Forward(target_params_.data(), x, g_.data(), &targets_ws_, pool);
  predictor_.Forward(predictor_params_.data(), x, f_.data(), &predictor_ws_, pool);
  const double sign = drnd_.bonus_sign == BonusSign::kPenalty ? 1.0 : -1.0;
  double sum = 0;
  for (int b = 0; b < B; ++b) {
    const double bonus = DrndBonus(&f_[size_t(b) * D], &g_[size_t(b) * D], int64_t{B} * D,
                                   drnd_.bonus_targets, D, drnd_.scale_factor);
    penalty[b] = static_cast<float>(sign * drnd_.bonus_coef * bonus);
    sum += bonus;
  }
  bonus_mean_ = sum / B;
}

void Drnd::AuxiliaryUpdate(core::ThreadPool& pool, const SampledBatch& batch) {
  const int B = static_cast<int>(batch.batch_size), D = drnd_.bonus_dim;
  predictor_target_ = static_cast<int>(predictor_rng_.UniformInt(drnd_.bonus_targets));
  const kernels::EnsembleInput x = BonusInput(batch.obs_view(), batch.action.data());
  kernels::GatherMembers(targets_.shape(), target_params_.data(), &predictor_target_, 1,
                         chosen_params_.data());
  chosen_target_.Forward(chosen_params_.data(), x, g_.data(), &chosen_ws_, pool);
  predictor_.Forward(predictor_params_.data(), x, f_.data(), &predictor_ws_, pool);
  double loss = 0;
  const double scale = 2.0 / (double(B) * D);
  for (size_t i = 0; i < size_t(B) * D; ++i) {
    const double diff = double{f_[i]} - g_[i];
    loss += diff * diff;
    d_f_[i] = static_cast<float>(scale * diff);
  }
  predictor_loss_ = loss / (double(B) * D);
  RequireFinite(predictor_loss_, "DRND predictor loss", update_index_);
  predictor_.Backward(predictor_params_.data(), x, predictor_ws_, d_f_.data(),
                      predictor_grads_.data(), {}, nullptr, pool);
  kernels::AdamStep({.lr = drnd_.predictor_lr}, predictor_adam_, predictor_params_,
                    predictor_grads_, pool);
}

void Drnd::AppendMetrics(std::vector<Metric>& metrics) const {
  metrics.push_back({"bonus_mean", bonus_mean_});
  metrics.push_back({"predictor_loss", predictor_loss_});
}

void Drnd::VisitState(StateVisit& v) {
  Sac::VisitState(v);
  v.Array("drnd_predictor.params", predictor_params_).Adam("drnd_predictor", predictor_adam_);
  v.Streams("drnd_rng", {&predictor_rng_, 1});
  std::array metrics{bonus_mean_, predictor_loss_};
  v.Value("drnd_metrics", metrics);
  if (v.loading()) {
    bonus_mean_ = metrics[0];
    predictor_loss_ = metrics[1];
    ListMetrics();
  }
}

ExportLayout Drnd::Export() {
  ExportLayout layout = Sac::Export();
  layout.networks.push_back({"drnd_target", targets_.shape(), target_params_});
  layout.networks.push_back({"drnd_predictor", predictor_.shape(), predictor_params_, false});
  layout.metadata.emplace_back("bonus_targets", std::to_string(drnd_.bonus_targets));
  layout.informational.emplace_back(
      "bonus_sign", drnd_.bonus_sign == BonusSign::kPenalty ? "penalty" : "exploration");
  return layout;
}

std::vector<GemmPass> Drnd::UpdateGemms() const {
  std::vector<GemmPass> passes = Sac::UpdateGemms();
  const int B = dims_.batch_size;
  using G = GemmPass;
  passes.insert(passes.begin() + 2, {{kPhaseTarget, targets_.shape(), B, G::kForward},
                                     {kPhaseTarget, predictor_.shape(), B, G::kForward}});
  passes.push_back({kPhaseAuxiliary, chosen_target_.shape(), B, G::kForward});
  passes.push_back({kPhaseAuxiliary, predictor_.shape(), B, G::kForward});
  passes.push_back({kPhaseAuxiliary, predictor_.shape(), B, G::kBackwardParams});
  return passes;
}

}  // namespace pbac::agents
