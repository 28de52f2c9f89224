// pbac-bench: the profiler users tune with (README.md, "pbac-bench").
//   pbac-bench env     --env ID --num-envs N --threads T      VecEnv steps/s, ratio to raw mj_step
//   pbac-bench update  --agent NAME --env ID --num-critics K --batch-size B --width W --threads T
//                                                             updates/s, phases, ratio to the floor
//   pbac-bench train   --agent NAME --env ID --steps N [...]  env steps/s of real training, phases
//   pbac-bench sweep   --bench env|update|train --num-critics 2,5,10 ...  table, sweep.{json,csv,png}
//   pbac-bench suggest --env ID --budget-hours H --steps N    settings that fit the budget
// Common flags: --threads, --repetitions (5), --min-time (s per repetition), --warmup (s), --json,
// --out DIR (sweep). Errors print one line "pbac-bench: <message>" and exit with the code of their
// class (2 usage: unknown flag or subcommand, bad number, K < 2, bad thread count, unknown env or
// agent, impossible budget).
#include <cmath>
#include <cstdio>
#include <new>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "provenance/provenance.h"
#include "agents/registry.h"
#include "apps/pbac-bench/report.h"
#include "apps/pbac-bench/suggest.h"
#include "bench/measure.h"
#include "bench/measure_env.h"
#include "apps/pbac-bench/measure_train.h"
#include "bench/measure_update.h"
#include "core/config.h"
#include "core/error.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "core/strings.h"
#include "vecenv/registry.h"

namespace pbac::app {
namespace {

using nlohmann::json;

// Every flag of every subcommand; list-valued where sweep may sweep it. Empty = the bench's
// default.
struct Args {
  std::string bench;  // sweep
  std::string agent = "pbac";
  std::string env = "hopper";
  std::vector<int> num_critics, batch_size, width, num_envs, threads;
  std::vector<int> model_threads;  // update only
  std::vector<double> updates_per_step;
  int64_t steps = -1;
  int64_t warmup_steps = -1;
  int eval_episodes = 10;
  int64_t eval_frequency = 0;
  uint64_t seed = 1;
  bool diagnostics = true;
  double budget_hours = std::nan("");
  bench::MeasureOptions measure;
  bool json = false;
  std::string out = "bench_results";
};

void AddCommon(CLI::App* cmd, Args& a, bool lists) {
  // Always split at commas, so that a list outside sweep gets a clear message (One()).
  cmd->add_option("--threads", a.threads,
                  lists ? "worker threads (including the caller; default 1); comma list"
                        : "worker threads (including the caller; default 1)")
      ->delimiter(',');
  cmd->add_option("--repetitions", a.measure.repetitions, "repeated measurements (median, min, max; default 5)");
  cmd->add_option("--min-time", a.measure.min_time_s, "seconds per repetition (default 0.5)");
  cmd->add_option("--warmup", a.measure.warmup_s, "seconds of untimed warm-up (default 0.2)");
  cmd->add_flag("--json", a.json, "JSON on stdout instead of the table");
}

void AddShape(CLI::App* cmd, Args& a, bool lists) {
  for (auto [name, target, help] :
       {std::tuple{"--num-critics", &a.num_critics, "K: critics (model.num_critics; default: the agent's)"},
        std::tuple{"--batch-size", &a.batch_size, "minibatch size (default 256, as training.batch_size)"},
        std::tuple{"--width", &a.width, "hidden width of every network (default: the agent's)"}}) {
    cmd->add_option(name, *target, lists ? std::string(help) + "; comma list" : help)->delimiter(',');
  }
}

void AddTrain(CLI::App* cmd, Args& a, bool lists) {
  const char* list = lists ? "; comma list" : "";
  cmd->add_option("--num-envs", a.num_envs, std::string("parallel envs (default: env 16, train 1)") + list)->delimiter(',');
  cmd->add_option("--updates-per-step", a.updates_per_step,
                  std::string("gradient updates per env step (train)") + list)
      ->delimiter(',');
  cmd->add_option("--steps", a.steps, "env steps of each training run (train; default 5000)");
  cmd->add_option("--warmup-steps", a.warmup_steps,
                  "uniform-random steps before learning (train; default min(1000, steps / 5))");
  cmd->add_option("--eval-episodes", a.eval_episodes, "episodes per evaluation (train)");
  cmd->add_option("--eval-frequency", a.eval_frequency,
                  "env steps between evaluations (train; 0: start and end only)");
  cmd->add_option("--seed", a.seed, "seed (train)");
  cmd->add_flag("!--no-diagnostics", a.diagnostics,
                "train without the exploration diagnostics (train; their cost is the difference)");
}

template <typename T>
T One(const std::vector<T>& values, const char* flag, T fallback) {
  if (values.empty()) return fallback;
  if (values.size() > 1) {
    core::Fail(core::ErrorKind::kUsage, "{} takes one value here; lists are for `pbac-bench sweep`",
               flag);
  }
  return values[0];
}

bench::EnvRequest EnvRequestFor(const Args& a) {
  return {.env = a.env, .num_envs = One(a.num_envs, "--num-envs", 16),
          .threads = One(a.threads, "--threads", 1)};
}

// What is not given stays the agent's default.
bench::AgentShape AgentShapeFor(const Args& a) {
  const auto given = [](const std::vector<int>& values, const char* flag) -> std::optional<int> {
    if (values.empty()) return std::nullopt;
    return One(values, flag, 0);
  };
  return {.agent = a.agent, .num_critics = given(a.num_critics, "--num-critics"),
          .batch_size = given(a.batch_size, "--batch-size"), .width = given(a.width, "--width")};
}

bench::UpdateRequest UpdateRequestFor(const Args& a) {
  return {.shape = AgentShapeFor(a), .env = a.env, .threads = One(a.threads, "--threads", 1),
          .model_threads = a.model_threads};
}

bench::TrainRequest TrainRequestFor(const Args& a) {
  bench::TrainRequest r;
  r.env = a.env;
  r.shape = AgentShapeFor(a);
  r.threads = One(a.threads, "--threads", 1);
  r.num_envs = One(a.num_envs, "--num-envs", 1);
  r.updates_per_step = One(a.updates_per_step, "--updates-per-step", 1.0);
  if (a.steps >= 0) r.steps = a.steps;
  r.warmup_steps = a.warmup_steps >= 0 ? a.warmup_steps : std::min<int64_t>(1000, r.steps / 5);
  r.eval_episodes = a.eval_episodes;
  r.eval_frequency = a.eval_frequency;
  r.seed = a.seed;
  r.diagnostics = a.diagnostics;
  return r;
}

json Measure(const std::string& bench, const Args& a) {
  if (bench == "env") return bench::MeasureEnv(EnvRequestFor(a), a.measure);
  if (bench == "update") return bench::MeasureUpdate(UpdateRequestFor(a), a.measure);
  return bench::MeasureTrain(TrainRequestFor(a), a.measure);
}

// Sweep flags a bench does not use would only repeat the same measurement: refused.
void RequireApplicable(const std::string& bench, const Args& a) {
  auto refuse = [&](bool given, const char* flag) {
    if (given) core::Fail(core::ErrorKind::kUsage, "{} does not apply to --bench {}", flag, bench);
  };
  if (bench == "env") {
    refuse(!a.num_critics.empty(), "--num-critics");
    refuse(!a.batch_size.empty(), "--batch-size");
    refuse(!a.width.empty(), "--width");
  }
  if (bench == "update") refuse(!a.num_envs.empty(), "--num-envs");
  if (bench != "train") refuse(!a.updates_per_step.empty(), "--updates-per-step");
}

// Fails before any measurement if any point of the request is bad.
void Validate(const std::string& bench, const Args& a) {
  a.measure.Validate();
  if (bench == "env") {
    const bench::EnvRequest r = EnvRequestFor(a);
    core::RequireConfig(r.num_envs >= 1, "--num-envs", r.num_envs, "an integer >= 1");
    core::ThreadPool::RequireValidThreadCount("--threads", r.threads);
    (void)vecenv::MakeTask(a.env);  // unknown ids name the closest one
  } else if (bench == "update") {
    bench::ValidateUpdateRequest(UpdateRequestFor(a));
  } else {
    bench::ValidateTrainRequest(TrainRequestFor(a));
  }
}

void Print(const std::vector<json>& points, bool as_json, bool as_array) {
  if (as_json) {
    std::cout << (as_array ? json(points) : points[0]).dump(2) << "\n";
    return;
  }
  std::cout << MachineText(points[0]["machine"]) << "\n" << TableText(points);
}

// The cartesian product of the swept lists, in flag order (the last one varies fastest).
std::vector<Args> SweepPoints(const Args& a, std::vector<std::string>& swept) {
  std::vector<Args> points = {a};
  auto expand = [&](auto member, const char* key) {
    const auto& values = a.*member;
    if (values.size() > 1) swept.push_back(key);
    if (values.empty()) return;
    std::vector<Args> next;
    for (const Args& p : points) {
      for (const auto& v : values) {
        Args q = p;
        q.*member = {v};
        next.push_back(q);
      }
    }
    points = next;
  };
  expand(&Args::num_critics, "num_critics");
  expand(&Args::batch_size, "batch_size");
  expand(&Args::width, "width");
  expand(&Args::num_envs, "num_envs");
  expand(&Args::updates_per_step, "updates_per_step");
  expand(&Args::threads, "threads");
  return points;
}

int Run(int argc, char** argv) {
  CLI::App app{"pbac-bench: throughput, phase breakdown and ensemble size against speed"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "pbac-bench 0.1.0");
  std::string log_level = "warning";
  app.add_option("--log-level", log_level, "debug, info, warning, error or off");
  Args a;
  CLI::App* env_cmd = app.add_subcommand("env", "VecEnv steps/s and the ratio to a raw mj_step loop");
  env_cmd->add_option("--env", a.env, "task id (see `pbac envs`)");
  env_cmd->add_option("--num-envs", a.num_envs, "parallel envs (default 16)")->delimiter(',');
  AddCommon(env_cmd, a, false);

  CLI::App* update_cmd = app.add_subcommand(
      "update", "updates/s, time per phase, and the ratio to the GEMM-only floor");
  const std::string known_agents = "agent (" + core::JoinComma(agents::AlgorithmNames()) + ")";
  update_cmd->add_option("--agent", a.agent, known_agents);
  update_cmd->add_option("--env", a.env, "task id: obs and action dims");
  AddShape(update_cmd, a, false);
  AddCommon(update_cmd, a, false);
  update_cmd
      ->add_option("--model-threads", a.model_threads,
                   "thread counts to predict from a traced one-thread run (list scheduling of "
                   "each parallel region; comma list, e.g. 4,8,16,32,64)")
      ->delimiter(',');

  CLI::App* train_cmd = app.add_subcommand(
      "train", "env steps/s of real training: env / act / buffer / update / eval / logging");
  train_cmd->add_option("--agent", a.agent, known_agents);
  train_cmd->add_option("--env", a.env, "task id");
  AddShape(train_cmd, a, false);
  AddTrain(train_cmd, a, false);
  AddCommon(train_cmd, a, false);

  CLI::App* sweep_cmd = app.add_subcommand(
      "sweep", "any bench over comma lists: table, sweep.json, sweep.csv, sweep.png in --out");
  sweep_cmd->add_option("--bench", a.bench, "env, update or train")
      ->required()
      ->check(CLI::IsMember({"env", "update", "train"}));
  sweep_cmd->add_option("--agent", a.agent, known_agents + " (update, train)");
  sweep_cmd->add_option("--env", a.env, "task id");
  sweep_cmd->add_option("--out", a.out, "folder for sweep.json, sweep.csv, sweep.png");
  AddShape(sweep_cmd, a, true);
  AddTrain(sweep_cmd, a, true);
  AddCommon(sweep_cmd, a, true);

  SuggestArgs s;
  CLI::App* suggest_cmd = app.add_subcommand(
      "suggest", "K, batch size, updates per step, num_envs and threads that fit a time budget");
  suggest_cmd->add_option("--env", s.env, "task id")->required();
  suggest_cmd->add_option("--budget-hours", s.budget_hours, "wall-clock budget in hours")->required();
  suggest_cmd->add_option("--steps", s.steps, "env steps of the run")->required();
  suggest_cmd->add_option("--batch-size", s.batch_size, "minibatch size (default 256)");
  suggest_cmd->add_option("--width", s.width, "hidden width (default 256)");
  suggest_cmd->add_option("--threads", s.threads, "thread counts to try (default 1..cores)")
      ->delimiter(',');
  suggest_cmd->add_option("--repetitions", s.measure.repetitions, "repeated measurements (3)");
  suggest_cmd->add_option("--min-time", s.measure.min_time_s, "seconds per repetition (0.2)");
  suggest_cmd->add_option("--warmup", s.measure.warmup_s, "seconds of warm-up (0.1)");
  suggest_cmd->add_flag("--json", s.json, "JSON on stdout instead of the text");

  try {
    // CLI11 drops empty items of a delimited list ("2,,5" is 2,5) and keeps repeats: a list is
    // checked whole first, so a typo is refused rather than measured as something else.
    for (int i = 1; i < argc; ++i) {
      const std::string flag = argv[i];
      for (const char* list : {"--num-critics", "--batch-size", "--width", "--num-envs", "--threads",
                               "--updates-per-step", "--model-threads"}) {
        if (flag == list && i + 1 < argc) core::SplitCommaList(argv[i + 1], list);
        if (flag.starts_with(std::string(list) + "=")) core::SplitCommaList(flag.substr(flag.find('=') + 1), list);
      }
    }
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    std::fprintf(stderr, "pbac-bench: %s\n", e.what());
    return core::ExitCode(core::ErrorKind::kUsage);
  } catch (const core::Error& e) {
    std::fprintf(stderr, "pbac-bench: %s\n", e.what());
    return e.exit_code();
  }
  try {
    core::InitLogging(core::ParseLogLevel(log_level));
    if (*suggest_cmd) return RunSuggest(s);
    if (*sweep_cmd) {
      RequireApplicable(a.bench, a);
      core::RequireOutputFolder("--out", a.out);
      std::vector<std::string> swept;
      const std::vector<Args> points = SweepPoints(a, swept);
      for (const Args& p : points) Validate(a.bench, p);
      std::vector<json> results;
      for (size_t i = 0; i < points.size(); ++i) {
        if (!a.json) std::fprintf(stderr, "pbac-bench sweep: point %zu/%zu\n", i + 1, points.size());
        results.push_back(Measure(a.bench, points[i]));
      }
      Print(results, a.json, true);
      WriteSweepFiles(a.out, results, swept);
      if (!a.json) std::printf("wrote %s/sweep.json, sweep.csv, sweep.png\n", a.out.c_str());
      return 0;
    }
    const std::string bench = *env_cmd ? "env" : *update_cmd ? "update" : "train";
    Validate(bench, a);
    Print({Measure(bench, a)}, a.json, false);
  } catch (const core::Error& e) {
    std::fprintf(stderr, "pbac-bench: %s\n", e.what());
    return e.exit_code();
  } catch (const std::bad_alloc&) {
    // An allocation the estimate before the run did not foresee (or memory taken by others):
    // the machine's state, not a bug in pbac, so the I/O-class exit code, never "internal error".
    std::fprintf(stderr, "pbac-bench: out of memory: an allocation failed; lower the run's sizes "
                 "(--width, --num-critics, --batch-size, --num-envs) or free memory\n");
    return core::ExitCode(core::ErrorKind::kIo);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbac-bench: internal error: %s\n", e.what());
    return core::ExitCode(core::ErrorKind::kInternal);
  }
  return 0;
}

}  // namespace
}  // namespace pbac::app

int main(int argc, char** argv) { return pbac::app::Run(argc, argv); }
