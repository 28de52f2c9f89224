// `pbac-bench update`: an agent's full gradient update against the GEMM-only floor of the same
// shapes, side by side in one run, with the time of each phase (agents/update_phases.h).
//
// Agents are built in one place (MakeUpdateSubject in measure_update.cc): a baseline joins by
// adding its name to KnownAgents() and a branch there that returns its update and its floor.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/measure.h"

namespace pbac::bench {

struct UpdateRequest {
  std::string agent = "pbac";
  std::string env = "hopper";  // obs_dim and act_dim come from the task
  int num_critics = 10;
  int batch_size = 256;
  int width = 256;  // hidden width of critics and actor
  int threads = 1;
};

// Agent names `update` accepts.
std::vector<std::string> KnownAgents();
// Throws core::Error(kUsage) for an unknown agent (naming the known ones), K < 2, a bad batch
// size, width or thread count, or an unknown env id.
void ValidateUpdateRequest(const UpdateRequest& request);

// One point of the JSON schema (README.md, pbac-bench): bench "update", updates_per_s,
// floor_updates_per_s, ratio_to_floor (median update time / median floor time per iteration),
// gflops (the floor's GEMM flops per update at the update's rate), phases (ms per update, median
// over repetitions), floor_phases, and the machine block.
nlohmann::json MeasureUpdate(const UpdateRequest& request, const MeasureOptions& options);

}  // namespace pbac::bench
