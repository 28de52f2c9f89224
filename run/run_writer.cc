#include "run/run_writer.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <cstdlib>
#include <ctime>
#include <functional>

#include <fmt/format.h>

#include "agents/train/statistics.h"
#include "core/dir_lock.h"
#include "core/error.h"

namespace pbac::run {
namespace {

constexpr int kSchemaVersion = 1;

std::string RunId(const nlohmann::json& config) {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof(stamp), "%Y%m%d-%H%M%S", &utc);
  const size_t hash = std::hash<std::string>{}(config.dump());
  return fmt::format("{}-{:08x}", stamp, static_cast<uint32_t>(hash));
}

std::ofstream Open(const std::filesystem::path& path) {
  std::ofstream out(path, std::ios::out | std::ios::trunc);
  if (!out) {
    core::Fail(core::ErrorKind::kIo, "cannot create {}: {}", path.string(), std::strerror(errno));
  }
  return out;
}

}  // namespace

nlohmann::json JsonNumber(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  return value;
}

RunWriter::RunWriter(std::filesystem::path dir, int64_t log_every_updates)
    : dir_(std::move(dir)),
      log_every_updates_(log_every_updates),
      start_(std::chrono::steady_clock::now()) {}

namespace {

nlohmann::json CoverageAxisJson(const vecenv::CoverageAxis& axis) {
  return {{"label", axis.label}, {"min", axis.min}, {"max", axis.max}};
}

// diagnostics.jsonl's first line.
nlohmann::json DiagnosticsSchema(const vecenv::CoverageProjection& coverage) {
  nlohmann::json projection = nullptr;
  if (coverage.defined()) {
    projection = {{"x", CoverageAxisJson(coverage.x)},
                  {"y", CoverageAxisJson(coverage.y)},
                  {"cells_per_axis", train::kCoverageCells}};
  }
  return {{"schema", {{"version", 1}, {"key", "step"}, {"coverage", projection}}}};
}

}  // namespace

RunWriter::RunWriter(const std::filesystem::path& result_root, const RunInfo& info,
                     int64_t log_every_updates, bool overwrite)
    : RunWriter(result_root / info.env_id / info.algo / fmt::format("seed_{:03d}", info.seed) /
                    RunId(info.config),
                log_every_updates) {
  std::error_code ec;
  if (std::filesystem::exists(dir_, ec)) {
    if (!overwrite) {
      core::Fail(core::ErrorKind::kUsage,
                 "run folder {} exists already; pass --resume auto to continue that run or "
                 "--overwrite to replace it",
                 dir_.string());
    }
    {
      const core::DirLock old = core::DirLock::Acquire(dir_, "run folder");  // not while written
      std::filesystem::remove_all(dir_, ec);
    }
    if (ec) core::Fail(core::ErrorKind::kIo, "cannot replace {}: {}", dir_.string(), ec.message());
  }
  std::filesystem::create_directories(dir_, ec);
  if (ec) core::Fail(core::ErrorKind::kIo, "cannot create run folder {}: {}", dir_.string(), ec.message());
  lock_.emplace(core::DirLock::Acquire(dir_, "run folder"));
  WriteConfig(info);
  Create(metrics_, "metrics.jsonl");
  std::vector<std::string> tags = {"charts/episodic_return", "charts/episodic_length",
                                    "charts/physics_reset"};
  for (const std::string& name : info.update_metrics) tags.push_back("losses/" + name);
  tags.insert(tags.end(), {"eval/mean_return", "eval/iqm_return"});
  if (info.success) tags.push_back("eval/success_rate");
  if (info.diagnostics) {
    tags.insert(tags.end(), {"diagnostics/critic_std_probe", "diagnostics/critic_std_batch",
                             "diagnostics/head_std_probe", "diagnostics/episodes",
                             "diagnostics/rewarded_episodes", "diagnostics/rewarded_episode_share"});
    if (info.coverage.defined()) tags.push_back("diagnostics/coverage_cells");
  }
  WriteLine(metrics_,
            nlohmann::json{{"schema", {{"version", kSchemaVersion}, {"key", "step"}, {"tags", tags}}}}
                .dump());
  Create(timing_, "timing.jsonl");
  Create(eval_, "eval.csv");
  success_ = info.success;
  WriteLine(eval_, success_ ? "step,episode,return,length,success" : "step,episode,return,length");
  Create(episodes_, "episodes.csv");
  WriteLine(episodes_,
            fmt::format("#{}", nlohmann::json{{"t_start", static_cast<double>(std::time(nullptr))},
                                              {"env_id", info.env_id}}
                                   .dump()));
  WriteLine(episodes_, "r,l,t");
  if (info.diagnostics) {
    diagnostics_.emplace();
    Create(*diagnostics_, "diagnostics.jsonl");
    WriteLine(*diagnostics_, DiagnosticsSchema(info.coverage).dump());
  }
}

namespace {

// Cuts `path` after its first `lines` lines; returns the text of the last line kept.
std::string KeepLines(const std::filesystem::path& path, int64_t lines) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    core::Fail(core::ErrorKind::kIo, "cannot resume: {} is missing ({})", path.string(),
               std::strerror(errno));
  }
  std::string line, last;
  int64_t kept = 0;
  std::streamoff bytes = 0;
  while (kept < lines && std::getline(in, line)) {
    if (in.eof()) break;  // a last line without its newline was cut by a crash: not kept
    bytes = in.tellg();
    last = line;
    ++kept;
  }
  if (kept < lines) {
    core::Fail(core::ErrorKind::kIo,
               "cannot resume: {} has {} complete lines, the checkpoint expects {}", path.string(),
               kept, lines);
  }
  in.close();
  std::error_code ec;
  std::filesystem::resize_file(path, static_cast<uintmax_t>(bytes), ec);
  if (ec) core::Fail(core::ErrorKind::kIo, "cannot truncate {}: {}", path.string(), ec.message());
  return last;
}

}  // namespace

RunWriter RunWriter::Resume(const std::filesystem::path& dir, core::DirLock lock,
                            const RunInfo& info, int64_t log_every_updates, const State& state) {
  RunWriter w(dir, log_every_updates);
  w.success_ = info.success;
  w.lock_.emplace(std::move(lock));
  w.WriteConfig(info);
  // A finished run continued to more steps is unfinished again until its new end.
  std::error_code removed;
  std::filesystem::remove(dir / "summary.json", removed);
  const auto reopen = [&](File& file, const char* name, int64_t lines) {
    const std::string last = KeepLines(dir / name, lines);
    file.name = name;
    file.lines = lines;
    file.out.open(dir / name, std::ios::out | std::ios::app);
    if (!file.out) {
      core::Fail(core::ErrorKind::kIo, "cannot open {}: {}", (dir / name).string(),
                 std::strerror(errno));
    }
    return last;
  };
  reopen(w.metrics_, "metrics.jsonl", state.metrics_lines);
  reopen(w.eval_, "eval.csv", state.eval_lines);
  // The clock goes on from the last time the files recorded (wall-clock figures only).
  const std::string last_timing = reopen(w.timing_, "timing.jsonl", state.timing_lines);
  const std::string last_episode = reopen(w.episodes_, "episodes.csv", state.episodes_lines);
  if (state.timing_lines > 0) {
    const auto j = nlohmann::json::parse(last_timing, nullptr, /*allow_exceptions=*/false);
    if (j.is_object() && j.contains("time/elapsed_s") && j["time/elapsed_s"].is_number()) {
      w.last_timing_seconds_ = j["time/elapsed_s"].get<double>();
      w.elapsed_before_ = w.last_timing_seconds_;
    }
  }
  if (state.episodes_lines > 2) {
    const size_t comma = last_episode.rfind(',');
    if (comma != std::string::npos) {
      w.elapsed_before_ = std::max(w.elapsed_before_, std::atof(last_episode.c_str() + comma + 1));
    }
  }
  if (info.diagnostics) {
    if (state.diagnostics_lines < 1) {
      core::Fail(core::ErrorKind::kInputData,
                 "cannot resume {}: the checkpoint was written without diagnostics.jsonl, and "
                 "this run has training.diagnostics = true",
                 dir.string());
    }
    w.diagnostics_.emplace();
    reopen(*w.diagnostics_, "diagnostics.jsonl", state.diagnostics_lines);
  }
  w.last_timing_step_ = state.last_timing_step;
  return w;
}

RunWriter::State RunWriter::CurrentState() {
  FlushAll();
  return {metrics_.lines,     timing_.lines,
          eval_.lines,        episodes_.lines,
          diagnostics_ ? diagnostics_->lines : 0, last_timing_step_};
}

void RunWriter::WriteConfig(const RunInfo& info) const {
  const std::filesystem::path path = dir_ / "config.json";
  std::ofstream out = Open(path);
  out << nlohmann::json{{"config", info.config}, {"provenance", info.provenance}}.dump(2) << '\n';
  if (!out.flush()) {
    core::Fail(core::ErrorKind::kIo, "cannot write {}: {}", path.string(), std::strerror(errno));
  }
}

void RunWriter::Create(File& file, const char* name) {
  file.name = name;
  file.out = Open(dir_ / name);
}

namespace {
[[noreturn]] void FailFileWrite(const std::filesystem::path& path) {
  const int err = errno;
  if (core::IsOutOfSpace(err)) {
    core::Fail(core::ErrorKind::kIo,
               "no space left writing {}: {}; the last checkpoint is intact: free space and "
               "continue with --resume auto",
               path.string(), std::strerror(err));
  }
  core::Fail(core::ErrorKind::kIo, "cannot write {}: {}", path.string(), std::strerror(err));
}
}  // namespace

void RunWriter::WriteLine(File& file, const std::string& line) {
  file.out << line << '\n';
  if (!file.out) FailFileWrite(dir_ / file.name);
  ++file.lines;
}

void RunWriter::FlushAll() {
  for (File* f : {&metrics_, &timing_, &eval_, &episodes_}) {
    f->out.flush();
    if (!f->out) FailFileWrite(dir_ / f->name);
  }
  if (diagnostics_) {
    diagnostics_->out.flush();
    if (!diagnostics_->out) FailFileWrite(dir_ / diagnostics_->name);
  }
}

double RunWriter::ElapsedSeconds() const {
  return elapsed_before_ +
         std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void RunWriter::OnEpisode(const train::EpisodeRecord& e) {
  nlohmann::json line{{"step", e.global_step},
                      {"charts/episodic_return", JsonNumber(e.episode_return)},
                      {"charts/episodic_length", e.length}};
  if (e.physics_reset) line["charts/physics_reset"] = 1;
  WriteLine(metrics_, line.dump());
  WriteLine(episodes_, fmt::format("{},{},{:.6f}", e.episode_return, e.length, ElapsedSeconds()));
}

void RunWriter::OnUpdate(int64_t global_step, int64_t update,
                         std::span<const agents::Metric> metrics) {
  if (log_every_updates_ <= 0 || update % log_every_updates_ != 0) return;
  nlohmann::json line{{"step", global_step}, {"update", update}};
  for (const agents::Metric& m : metrics) {
    line[fmt::format("losses/{}", m.name)] = JsonNumber(m.value);
  }
  WriteLine(metrics_, line.dump());
  const double now = ElapsedSeconds();
  const double sps = now > last_timing_seconds_
                         ? static_cast<double>(global_step - last_timing_step_) /
                               (now - last_timing_seconds_)
                         : 0.0;
  WriteLine(timing_,
            nlohmann::json{{"step", global_step}, {"charts/SPS", sps}, {"time/elapsed_s", now}}
                .dump());
  last_timing_step_ = global_step;
  last_timing_seconds_ = now;
}

void RunWriter::OnEval(const train::EvalRecord& e) {
  PBAC_CHECK(e.has_success() == success_ && (!success_ || e.successes.size() == e.returns.size()),
             "evaluation at step {}: {} successes for {} episodes, the run folder expects {}",
             e.global_step, e.successes.size(), e.returns.size(), success_ ? "one each" : "none");
  for (size_t i = 0; i < e.returns.size(); ++i) {
    if (success_) {
      WriteLine(eval_, fmt::format("{},{},{},{},{}", e.global_step, i, e.returns[i], e.lengths[i],
                                   static_cast<int>(e.successes[i])));
    } else {
      WriteLine(eval_, fmt::format("{},{},{},{}", e.global_step, i, e.returns[i], e.lengths[i]));
    }
  }
  nlohmann::json line{{"step", e.global_step},
                      {"eval/mean_return", JsonNumber(e.mean_return())},
                      {"eval/iqm_return", JsonNumber(train::InterquartileMean(e.returns))}};
  if (success_) line["eval/success_rate"] = JsonNumber(e.success_rate());
  WriteLine(metrics_, line.dump());
  FlushAll();
}

void RunWriter::OnDiagnostics(const train::DiagnosticsRecord& d) {
  const nlohmann::json scalars{
      {"critic_std_probe", JsonNumber(d.critic_std_probe)},
      {"critic_std_batch", JsonNumber(d.critic_std_batch)},
      {"head_std_probe", JsonNumber(d.head_std_probe)},
      {"episodes", d.episodes},
      {"rewarded_episodes", d.rewarded_episodes},
      {"rewarded_episode_share", JsonNumber(d.rewarded_episode_share())}};
  nlohmann::json metrics{{"step", d.global_step}};
  for (const auto& [key, value] : scalars.items()) metrics[fmt::format("diagnostics/{}", key)] = value;
  if (d.has_coverage) metrics["diagnostics/coverage_cells"] = d.coverage_cells;
  WriteLine(metrics_, metrics.dump());
  if (!diagnostics_) return;
  nlohmann::json line = scalars;
  line["step"] = d.global_step;
  if (d.has_coverage) {
    nlohmann::json cells = nlohmann::json::array();
    for (const train::CoverageCell& c : d.cells) cells.push_back({c.x, c.y, c.visits});
    line["coverage_cells"] = d.coverage_cells;
    line["cells"] = std::move(cells);
  }
  WriteLine(*diagnostics_, line.dump());
}

nlohmann::json RunWriter::Finish(const train::TrainResult& result) {
  std::vector<double> steps, means;
  for (const train::EvalRecord& e : result.evals) {
    steps.push_back(static_cast<double>(e.global_step));
    means.push_back(e.mean_return());
  }
  const train::EvalRecord* last = result.evals.empty() ? nullptr : &result.evals.back();
  const double wall = ElapsedSeconds();
  nlohmann::json summary{
      {"final_mean_return", JsonNumber(last ? last->mean_return() : 0.0)},
      {"final_iqm_return", JsonNumber(last ? train::InterquartileMean(last->returns) : 0.0)},
      {"normalized_auc", JsonNumber(train::NormalizedAreaUnderCurve(steps, means))},
      {"env_steps", result.env_steps},
      {"updates", result.updates},
      {"episodes", result.episodes},
      {"physics_resets", result.physics_resets},
      {"timing",
       {{"wall_time_s", wall},
        {"env_steps_per_s", wall > 0 ? static_cast<double>(result.env_steps) / wall : 0.0}}}};
  if (success_) {
    summary["final_success_rate"] = JsonNumber(last ? last->success_rate() : 0.0);
  }
  if (result.solved) {
    summary["stopped"] = "solved";
    summary["solved_step"] = result.solved_step;
  }
  File out;
  Create(out, "summary.json");
  WriteLine(out, summary.dump(2));
  FlushAll();
  return summary;
}

}  // namespace pbac::run
