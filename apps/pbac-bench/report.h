// pbac-bench's outputs from measured points (JSON objects, schema in bench/measure_*.h and
// README.md): the machine block, the table on stdout, the CSV and the sweep plot.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace pbac::app {

// "machine: <cpu>, <n> hardware threads, isa ..., <versions>, <build>" lines.
std::string MachineText(const nlohmann::json& machine);
// One table for points of one bench kind, a header row and one row per point.
std::string TableText(const std::vector<nlohmann::json>& points);
// CSV: a header row of flattened keys ("updates_per_s_median", "phase_target_ms",
// "machine_cpu", ...) and one row per point.
std::string CsvText(const std::vector<nlohmann::json>& points);
// The throughput each bench reports first: updates_per_s for update, env_steps_per_s otherwise.
const char* ThroughputKey(const std::string& bench);
// Writes sweep.json, sweep.csv and sweep.png into `dir` (created if missing); `swept` lists the
// swept parameters (JSON keys), the first is the x axis of the first panel, and threads (when
// swept) gets a panel of its own (drawn by pbac::plot, i.e. matplotlib). Throws core::Error(kIo)
// naming the file on failure; sweep.json and sweep.csv are written before the PNG is drawn.
void WriteSweepFiles(const std::string& dir, const std::vector<nlohmann::json>& points,
                     const std::vector<std::string>& swept);

}  // namespace pbac::app
