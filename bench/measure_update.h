// `pbac-bench update`: an agent's full gradient update against the GEMM-only floor of the same
// shapes, side by side in one run, with the time of each phase (agents/update_phases.h).
//
// Every algorithm of agents/registry.h is measured the same way (bench/bench_agent.h builds it);
// its floor is the GEMMs its Agent::UpdateGemms lists.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/bench_agent.h"
#include "bench/measure.h"

namespace pbac::bench {

struct UpdateRequest {
  AgentShape shape;            // the algorithm and what of its shape is given
  std::string env = "hopper";  // obs_dim and act_dim come from the task
  int threads = 1;
  // Thread counts to model (bench/thread_model.h) from a traced one-thread run; empty: none.
  std::vector<int> model_threads;
};

// Throws core::Error(kUsage) for an unknown agent (naming the known ones), a shape the agent
// refuses, a bad thread count, or an unknown env id.
void ValidateUpdateRequest(const UpdateRequest& request);

// One point of the JSON schema (README.md, pbac-bench): bench "update", updates_per_s,
// num_critics and width (null when the agent has no such key), batch_size, floor_updates_per_s,
// ratio_to_floor (median update time / median floor time per iteration),
// gflops (the floor's GEMM flops per update at the update's rate), floor_gflops (the same flops
// at the floor's rate), peak_gflops (bench/fma_peak.h: the FMA peak of each vector ISA on the
// same threads), share_of_peak and floor_share_of_peak (the two GFLOP/s over the best ISA's
// peak; null without a vector ISA), phases (ms per update, median over repetitions),
// floor_phases, and the machine block; with model_threads, thread_model
// (bench/thread_model.h's ThreadModelJson, from one-thread updates traced for min_time_s).
nlohmann::json MeasureUpdate(const UpdateRequest& request, const MeasureOptions& options);

}  // namespace pbac::bench
