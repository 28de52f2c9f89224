#include "agents/train/run_writer.h"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <functional>

#include <fmt/format.h>

#include "agents/train/statistics.h"
#include "core/error.h"

namespace pbac::train {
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

RunWriter::RunWriter(const std::filesystem::path& result_root, const RunInfo& info,
                     int64_t log_every_updates)
    : log_every_updates_(log_every_updates), start_(std::chrono::steady_clock::now()) {
  dir_ = result_root / info.env_id / info.algo / fmt::format("seed_{:03d}", info.seed) /
         RunId(info.config);
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec) core::Fail(core::ErrorKind::kIo, "cannot create run folder {}: {}", dir_.string(), ec.message());

  std::ofstream config = Open(dir_ / "config.json");
  WriteLine(config, "config.json",
            nlohmann::json{{"config", info.config}, {"provenance", info.provenance}}.dump(2));

  metrics_ = Open(dir_ / "metrics.jsonl");
  WriteLine(metrics_, "metrics.jsonl",
            nlohmann::json{{"schema",
                            {{"version", kSchemaVersion},
                             {"key", "step"},
                             {"tags",
                              {"charts/episodic_return", "charts/episodic_length",
                               "charts/physics_reset", "losses/critic_loss", "losses/emp",
                               "losses/kl_term", "losses/var_offset", "losses/actor_loss",
                               "losses/alpha_loss", "losses/alpha", "losses/qf_mean",
                               "losses/target_mean", "losses/log_pi_mean", "eval/mean_return",
                               "eval/iqm_return"}}}}}
                .dump());
  timing_ = Open(dir_ / "timing.jsonl");
  eval_ = Open(dir_ / "eval.csv");
  WriteLine(eval_, "eval.csv", "step,episode,return,length");
  episodes_ = Open(dir_ / "episodes.csv");
  WriteLine(episodes_, "episodes.csv",
            fmt::format("#{}", nlohmann::json{{"t_start", static_cast<double>(std::time(nullptr))},
                                              {"env_id", info.env_id}}
                                   .dump()));
  WriteLine(episodes_, "episodes.csv", "r,l,t");
}

void RunWriter::WriteLine(std::ofstream& out, const char* file_name, const std::string& line) {
  out << line << '\n';
  if (!out) {
    core::Fail(core::ErrorKind::kIo, "cannot write {}: {}", (dir_ / file_name).string(),
               std::strerror(errno));
  }
}

double RunWriter::ElapsedSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void RunWriter::OnEpisode(const EpisodeRecord& e) {
  nlohmann::json line{{"step", e.global_step},
                      {"charts/episodic_return", JsonNumber(e.episode_return)},
                      {"charts/episodic_length", e.length}};
  if (e.physics_reset) line["charts/physics_reset"] = 1;
  WriteLine(metrics_, "metrics.jsonl", line.dump());
  WriteLine(episodes_, "episodes.csv",
            fmt::format("{},{},{:.6f}", e.episode_return, e.length, ElapsedSeconds()));
}

void RunWriter::OnUpdate(int64_t global_step, int64_t update,
                         const agents::PbacUpdateMetrics& m) {
  if (log_every_updates_ <= 0 || update % log_every_updates_ != 0) return;
  const nlohmann::json line{{"step", global_step},
                            {"update", update},
                            {"losses/critic_loss", JsonNumber(m.critic_loss)},
                            {"losses/emp", JsonNumber(m.emp)},
                            {"losses/kl_term", JsonNumber(m.kl_term)},
                            {"losses/var_offset", JsonNumber(m.var_offset)},
                            {"losses/actor_loss", JsonNumber(m.actor_loss)},
                            {"losses/alpha_loss", JsonNumber(m.alpha_loss)},
                            {"losses/alpha", JsonNumber(m.alpha)},
                            {"losses/qf_mean", JsonNumber(m.q_mean)},
                            {"losses/target_mean", JsonNumber(m.target_mean)},
                            {"losses/log_pi_mean", JsonNumber(m.log_pi_mean)}};
  WriteLine(metrics_, "metrics.jsonl", line.dump());
  const double now = ElapsedSeconds();
  const double sps = now > last_timing_seconds_
                         ? static_cast<double>(global_step - last_timing_step_) /
                               (now - last_timing_seconds_)
                         : 0.0;
  WriteLine(timing_, "timing.jsonl",
            nlohmann::json{{"step", global_step}, {"charts/SPS", sps}, {"time/elapsed_s", now}}
                .dump());
  last_timing_step_ = global_step;
  last_timing_seconds_ = now;
}

void RunWriter::OnEval(const EvalRecord& e) {
  for (size_t i = 0; i < e.returns.size(); ++i) {
    WriteLine(eval_, "eval.csv",
              fmt::format("{},{},{},{}", e.global_step, i, e.returns[i], e.lengths[i]));
  }
  WriteLine(metrics_, "metrics.jsonl",
            nlohmann::json{{"step", e.global_step},
                           {"eval/mean_return", JsonNumber(e.mean_return())},
                           {"eval/iqm_return", JsonNumber(InterquartileMean(e.returns))}}
                .dump());
  for (std::ofstream* f : {&metrics_, &timing_, &eval_, &episodes_}) {
    f->flush();
    if (!*f) core::Fail(core::ErrorKind::kIo, "cannot flush files in {}", dir_.string());
  }
}

nlohmann::json RunWriter::Finish(const TrainResult& result) {
  std::vector<double> steps, means;
  for (const EvalRecord& e : result.evals) {
    steps.push_back(static_cast<double>(e.global_step));
    means.push_back(e.mean_return());
  }
  const EvalRecord* last = result.evals.empty() ? nullptr : &result.evals.back();
  const double wall = ElapsedSeconds();
  nlohmann::json summary{
      {"final_mean_return", JsonNumber(last ? last->mean_return() : 0.0)},
      {"final_iqm_return", JsonNumber(last ? InterquartileMean(last->returns) : 0.0)},
      {"normalized_auc", JsonNumber(NormalizedAreaUnderCurve(steps, means))},
      {"env_steps", result.env_steps},
      {"updates", result.updates},
      {"episodes", result.episodes},
      {"physics_resets", result.physics_resets},
      {"timing",
       {{"wall_time_s", wall},
        {"env_steps_per_s", wall > 0 ? static_cast<double>(result.env_steps) / wall : 0.0}}}};
  std::ofstream out = Open(dir_ / "summary.json");
  WriteLine(out, "summary.json", summary.dump(2));
  for (std::ofstream* f : {&metrics_, &timing_, &eval_, &episodes_}) f->flush();
  return summary;
}

void MultiSink::OnEpisode(const EpisodeRecord& e) {
  for (TrainSink* s : sinks_) s->OnEpisode(e);
}
void MultiSink::OnUpdate(int64_t step, int64_t update, const agents::PbacUpdateMetrics& m) {
  for (TrainSink* s : sinks_) s->OnUpdate(step, update, m);
}
void MultiSink::OnEval(const EvalRecord& e) {
  for (TrainSink* s : sinks_) s->OnEval(e);
}

}  // namespace pbac::train
