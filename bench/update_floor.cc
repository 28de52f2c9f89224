#include "bench/update_floor.h"

#include "core/rng.h"

namespace pbac::bench {

namespace {

bool SameGemms(const agents::GemmPass& a, const agents::GemmPass& b) {
  const kernels::EnsembleMlpShape &x = a.shape, &y = b.shape;
  return a.rows == b.rows && x.num_members == y.num_members && x.in_dim == y.in_dim &&
         x.hidden_dim == y.hidden_dim && x.num_layers == y.num_layers && x.out_dim == y.out_dim &&
         x.activation == y.activation;
}

}  // namespace

UpdateFloor::UpdateFloor(std::vector<agents::GemmPass> passes) : passes_(std::move(passes)) {
  for (size_t i = 0; i < passes_.size(); ++i) {
    size_t j = 0;
    while (j < i && !SameGemms(passes_[j], passes_[i])) ++j;
    if (j == i) floors_.push_back(std::make_shared<GemmFloor>(passes_[i].shape, passes_[i].rows));
    floors_of_pass_.push_back(j == i ? floors_.back() : floors_of_pass_[j]);
  }
}

void UpdateFloor::Run(core::ThreadPool& pool, core::PhaseTimer* timer) {
  using core::PhaseTimer;
  for (size_t i = 0; i < passes_.size(); ++i) {
    const agents::GemmPass& p = passes_[i];
    if (runs_ % p.every != 0) continue;
    PhaseTimer::Switch(timer, p.phase);
    switch (p.kind) {
      case agents::GemmPass::kForward: floors_of_pass_[i]->Forward(pool); break;
      case agents::GemmPass::kBackwardParams: floors_of_pass_[i]->BackwardParams(pool); break;
      case agents::GemmPass::kBackwardToInput:
        floors_of_pass_[i]->BackwardToInput(pool, p.input_grad_cols);
        break;
    }
  }
  PhaseTimer::Stop(timer);
  ++runs_;
}

double UpdateFloor::Flops() const {
  double flops = 0;
  for (size_t i = 0; i < passes_.size(); ++i) {
    const agents::GemmPass& p = passes_[i];
    double pass = 0;
    switch (p.kind) {
      case agents::GemmPass::kForward: pass = floors_of_pass_[i]->ForwardFlops(); break;
      case agents::GemmPass::kBackwardParams: pass = floors_of_pass_[i]->BackwardParamsFlops(); break;
      case agents::GemmPass::kBackwardToInput:
        pass = floors_of_pass_[i]->BackwardToInputFlops(p.input_grad_cols);
        break;
    }
    flops += pass / p.every;
  }
  return flops;
}

void FillRandomBatch(agents::SampledBatch& batch, uint64_t seed) {
  core::RngStream rng(seed, core::StreamPurpose::kTest, 0);
  for (float& v : batch.obs) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : batch.next_obs) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : batch.action) v = static_cast<float>(rng.Uniform(-1, 1));
  for (float& v : batch.reward) v = static_cast<float>(rng.Uniform(-1, 1));
  for (auto& d : batch.terminated) d = rng.Bernoulli(0.02);
  for (auto& m : batch.masks) m = rng.Bernoulli(0.5);
}

}  // namespace pbac::bench
