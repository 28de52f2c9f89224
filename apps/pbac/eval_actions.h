// pbac eval --run DIR --observations FILE.csv: the trained agent's evaluation actions for given
// observations, printed as CSV instead of playing episodes (for checking an exported policy,
// e.g. tools/pbac_actor.py, against pbac itself).
//
//   const app::ObservationRows obs = app::ReadObservationsCsv("obs.csv", spec.obs_dim);
//   app::PrintEvalActions(trainer->agent(), pool, obs, /*max_batch=*/eval_episodes);
//
// Input: one observation per line, obs_dim comma-separated numbers, no header. Spaces and tabs
// around a number and a trailing '\r' are allowed; lines holding only whitespace are skipped;
// rows are named by their line number. A number is a decimal float with an optional sign and
// exponent ("-1.5", ".25", "3e-4"), parsed as a double and rounded to float (the agent's input
// type); it must be finite as a float.
// Output (stdout): one line per observation row, act_dim comma-separated actions formatted
// "{:.9g}" (every float round-trips), in the agent's units [-1, 1] (the env multiplies them by
// its action_scale, `pbac envs --json`).
// The actions come from the very calls evaluation makes: Agent::BeginEvaluation(0), then
// Agent::ActEval on consecutive chunks of up to `max_batch` rows (the run's eval_episodes, the
// most rows ActEval takes), as the successive steps of evaluation 0. For a deterministic
// evaluation action every row's action depends on that row only; for a sampled one (PBAC's
// mean_of_one_sample_per_head / mean_of_head_eval_actions, SAC's sample_mean) row i gets the
// noise of eval env (i mod max_batch) at step floor(i / max_batch).
// Errors (one line, naming the file): the file missing or a folder, no rows, a row with another
// count of values, a value that is not a number or not finite -> core::Error(kUsage) (exit 2)
// naming the row (line), the value and what was expected; a read error or a failed write to
// stdout -> kIo (exit 4).
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <vector>

#include "agents/agent.h"
#include "core/parallel.h"

namespace pbac::app {

// Observations read from a CSV file: rows x obs_dim floats, row-major.
struct ObservationRows {
  int64_t rows = 0;
  int obs_dim = 0;
  std::vector<float> values;
};

// Reads and validates `path` as described above.
ObservationRows ReadObservationsCsv(const std::filesystem::path& path, int obs_dim);

// The evaluation actions of every row (see above) written to `out` as CSV; act_dim is the
// agent's. max_batch >= 1 and at most the agent's max_eval_batch.
void WriteEvalActions(agents::Agent& agent, core::ThreadPool& pool, const ObservationRows& obs,
                      int max_batch, std::FILE* out);

// WriteEvalActions to stdout (obs.obs_dim must be the agent's); returns the process exit code
// (0).
int PrintEvalActions(agents::Agent& agent, core::ThreadPool& pool, const ObservationRows& obs,
                     int max_batch);

}  // namespace pbac::app
