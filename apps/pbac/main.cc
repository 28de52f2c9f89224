// pbac: the command-line front end.
//   pbac envs [--json]                 list every task
//   pbac algorithms [--json]           list every algorithm (--model.name)
//   pbac rollout --env ID ...          vectorized rollout with uniform random actions; prints
//                                      env steps/s
//   pbac train [--config F] [--key v]  train an agent (apps/pbac/train_command.h)
//   pbac sweep [FILE] [--algos ...]    many runs: algorithms x tasks x seeds (apps/pbac/sweep_command.h)
//   pbac report DIRS... --out DIR      compare runs: tables, statistics, figures
//   pbac eval --run DIR                re-evaluate a run's policy (final model or checkpoint);
//                                      --observations F.csv: print its actions for F's rows
//   pbac export --run DIR [--out F]    the run's networks as safetensors
// Errors print one line "pbac: <message>" and exit with the code of their class
// (2 usage, 3 input data, 4 I/O, 5 numerical, 70 internal).
#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <new>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "agents/registry.h"
#include "apps/pbac/model_commands.h"
#include "apps/pbac/render_command.h"
#include "apps/pbac/report_command.h"
#include "apps/pbac/sweep_command.h"
#include "apps/pbac/train_command.h"
#include "core/config.h"
#include "core/cpu_features.h"
#include "core/error.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "core/settings.h"
#include "core/strings.h"
#include "vecenv/mujoco_model.h"
#include "vecenv/registry.h"
#include "vecenv/task.h"
#include "vecenv/vec_env.h"

namespace pbac {
namespace {

// Name, summary, model.* keys and training defaults of every registered algorithm.
void ListAlgorithms(bool as_json) {
  nlohmann::json rows = nlohmann::json::array();
  for (const agents::AlgorithmInfo& a : agents::Algorithms()) {
    const std::unique_ptr<agents::AgentConfig> config = a.make_config(a.name);
    core::Settings settings;
    config->Register(settings);
    rows.push_back({{"name", a.name},
                    {"summary", a.summary},
                    {"updates_per_step", config->training_defaults().updates_per_step},
                    {"keys", settings.ToJson()}});
  }
  if (as_json) {
    std::cout << rows.dump(2) << "\n";
    return;
  }
  for (const auto& r : rows) {
    std::printf("%-9s %s\n", r["name"].get<std::string>().c_str(),
                r["summary"].get<std::string>().c_str());
  }
  std::printf("\n`pbac train --model.name NAME --help-keys` lists an algorithm's keys.\n");
}

void ListEnvs(bool as_json) {
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& id : vecenv::TaskIds()) {
    const auto task = vecenv::MakeTask(id);
    const vecenv::TaskSpec& s = task->spec();
    rows.push_back({{"id", s.id},
                    {"obs_dim", s.obs_dim},
                    {"act_dim", s.act_dim},
                    {"action_scale", s.action_scale},
                    {"frame_skip", s.frame_skip},
                    {"dt", s.dt()},
                    {"max_episode_steps", s.max_episode_steps},
                    {"reward_variant", s.reward_variant}});
  }
  if (as_json) {
    std::cout << rows.dump(2) << "\n";
    return;
  }
  std::printf("%-26s %7s %7s %7s %9s  %s\n", "id", "obs_dim", "act_dim", "dt", "max_steps",
              "reward");
  for (const auto& r : rows) {
    std::printf("%-26s %7d %7d %7.4g %9d  %s\n", r["id"].get<std::string>().c_str(),
                r["obs_dim"].get<int>(), r["act_dim"].get<int>(), r["dt"].get<double>(),
                r["max_episode_steps"].get<int>(), r["reward_variant"].get<std::string>().c_str());
  }
}

struct RolloutArgs {
  std::string env = "hopper";
  int num_envs = 16;
  int threads = 1;
  int64_t steps = 20000;  // env steps in total, over all envs
  uint64_t seed = 1;
  std::optional<double> delay;
  std::optional<double> ctrl_cost_weight;
  std::optional<std::string> model_file;
};

void Rollout(const RolloutArgs& args) {
  core::RequireConfig(args.steps >= 1, "--steps", args.steps, "an integer >= 1");
  core::ThreadPool::RequireValidThreadCount("--threads", args.threads);
  const auto task = vecenv::MakeTask(args.env, {args.delay, args.ctrl_cost_weight, args.model_file});
  vecenv::VecEnv envs(task, {.num_envs = args.num_envs, .seed = args.seed});
  core::ThreadPool pool(args.threads);
  const int act_dim = envs.spec().act_dim;
  vecenv::StepBuffers buf(envs);
  std::vector<float> actions(static_cast<size_t>(args.num_envs) * act_dim);
  std::vector<double> episode_return(args.num_envs, 0.0);
  double sum_final_returns = 0.0;
  int64_t finished = 0;
  core::RngStream policy_rng(args.seed, core::StreamPurpose::kPolicyNoise, 0);

  const auto start = std::chrono::steady_clock::now();
  envs.Reset(pool, buf.obs_view());
  const int64_t iterations = (args.steps + args.num_envs - 1) / args.num_envs;
  for (int64_t t = 0; t < iterations; ++t) {
    for (float& a : actions) a = static_cast<float>(policy_rng.Uniform(-1.0, 1.0));
    envs.Step(pool, {actions.data(), args.num_envs, act_dim}, buf.view());
    for (int i = 0; i < args.num_envs; ++i) {
      episode_return[i] += buf.reward[i];
      if (buf.terminated[i] || buf.truncated[i]) {
        sum_final_returns += episode_return[i];
        episode_return[i] = 0.0;
        ++finished;
      }
    }
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const vecenv::EnvCounters c = envs.TotalCounters();
  std::printf("env=%s num_envs=%d threads=%d isa=%s %s\n", envs.spec().id.c_str(), args.num_envs,
              args.threads, std::string(core::IsaName(core::ActiveIsa())).c_str(),
              std::string(vecenv::MujocoVersionString()).c_str());
  std::printf("env_steps=%lld episodes=%lld mean_episode_return=%.3f physics_resets=%lld\n",
              static_cast<long long>(c.steps), static_cast<long long>(finished),
              finished ? sum_final_returns / static_cast<double>(finished) : 0.0,
              static_cast<long long>(c.physics_resets));
  std::printf("wall_s=%.3f env_steps_per_s=%.0f\n", seconds, static_cast<double>(c.steps) / seconds);
}

int Main(int argc, char** argv) {
  CLI::App app{"pbac: PAC-Bayesian actor-critic and baselines on vectorized MuJoCo"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "pbac 0.1.0");
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "debug, info, warning, error or off");

  bool as_json = false;
  CLI::App* envs_cmd = app.add_subcommand("envs", "List every task");
  envs_cmd->add_flag("--json", as_json, "JSON array instead of a table");

  CLI::App* algorithms_cmd =
      app.add_subcommand("algorithms", "List every algorithm (--model.name)");
  algorithms_cmd->add_flag("--json", as_json, "JSON array (with each one's keys and defaults)");

  RolloutArgs rollout;
  CLI::App* rollout_cmd =
      app.add_subcommand("rollout", "Vectorized rollout with random actions; prints env steps/s");
  rollout_cmd->add_option("--env,--env-id", rollout.env, "task id (see `pbac envs`)");
  rollout_cmd->add_option("--num-envs", rollout.num_envs, "parallel envs");
  rollout_cmd->add_option("--threads", rollout.threads, "worker threads (including the caller)");
  rollout_cmd->add_option("--steps", rollout.steps, "env steps in total over all envs");
  rollout_cmd->add_option("--seed", rollout.seed, "seed");
  rollout_cmd->add_option("--delay", rollout.delay, "position-delay threshold c (locomotion)");
  rollout_cmd->add_option("--ctrl-cost-weight", rollout.ctrl_cost_weight, "control-cost weight");
  rollout_cmd->add_option("--model-file,--env.model_file", rollout.model_file,
                          "MJCF file loaded in place of the task's built-in model");

  app::TrainArgs train;
  CLI::App* train_cmd = app.add_subcommand(
      "train", "Train an agent: [--config FILE.toml] [--section.key value ...] [--help-keys]");
  train_cmd->allow_extras();  // every other argument is a config key, for core::Settings
  train_cmd->set_help_flag();  // train_command.cc prints train's own help (with the keys' defaults)
  train_cmd->add_flag("-h,--help", train.help, "train's usage and most used keys");
  train_cmd->add_flag("--help-keys", train.help_keys, "every key of the chosen algorithm");
  train_cmd->add_option("--config", train.config_path, "TOML file of keys");
  train_cmd->add_option("--resume", train.options.resume, "auto, never or a run folder/checkpoint");
  train_cmd->add_flag_callback(
      "--no-space-check", [&train] { train.options.space_check = false; },
      "skip the disk-space check");
  train_cmd->add_flag("--overwrite", train.options.overwrite,
                      "a new run replaces a folder of the same name");
  train_cmd->add_flag("--allow-changed-model", train.options.allow_changed_model,
                      "continue although env.model_file's content changed");

  app::SweepArgs sweep;
  CLI::App* sweep_cmd = app.add_subcommand(
      "sweep", "Run algorithms x tasks x seeds as pbac train runs, with a manifest; idempotent");
  sweep_cmd->add_option("file", sweep.file, "sweep file (TOML: algos, envs, seeds, [set])")
      ->check(CLI::ExistingFile);
  sweep_cmd->add_option("--algos", sweep.algos, "algorithms, e.g. pbac,sac,redq");
  sweep_cmd->add_option("--envs", sweep.envs, "tasks, e.g. hopper-verysparse,cartpole-swingup");
  sweep_cmd->add_option("--seeds", sweep.seeds, "seeds, e.g. 1-10 or 1,3,5");
  sweep_cmd->add_option("--set", sweep.set,
                        "KEY=VALUE (fixed) or KEY=V1,V2 (crossed), any pbac train key; repeatable");
  sweep_cmd->add_option("--out", sweep.out, "sweep folder (default sweeps/<file stem or sweep>)");
  CLI::Option* jobs_option =
      sweep_cmd->add_option("--jobs", sweep.jobs, "runs at once (slurm: the array's %N limit)")
          ->check(CLI::Range(1, 100000));
  sweep_cmd->add_option("--threads-per-run", sweep.threads_per_run, "system.threads of each run");
  sweep_cmd->add_option("--progress-every", sweep.progress_every_s,
                        "seconds between progress lines when stderr is not a terminal")
      ->check(CLI::Range(0.1, 86400.0));
  sweep_cmd->add_flag("--retry-failed", sweep.retry_failed, "run failed runs again");
  sweep_cmd->add_flag("--dry-run", sweep.dry_run, "list the runs and their state; start nothing");
  sweep_cmd->add_option("--status", sweep.status_dir, "show the state of the sweep in DIR");
  sweep_cmd->add_option("--executor", sweep.executor, "local (this machine) or slurm (sbatch)")
      ->check(CLI::IsMember({"local", "slurm"}));
  sweep_cmd->add_option("--partition", sweep.partition, "slurm: partition");
  sweep_cmd->add_option("--time", sweep.time_limit, "slurm: time limit of each task (e.g. 12:00:00)");
  sweep_cmd->add_option("--sbatch", sweep.sbatch_lines,
                        "slurm: an extra #SBATCH option, e.g. --sbatch=--mem=8G (repeatable)");

  app::ReportArgs report;
  CLI::App* report_cmd = app.add_subcommand(
      "report", "Compare runs: tables (report.md/.json/.csv), statistics and PNG figures");
  report_cmd->add_option("dirs", report.inputs, "run or sweep folders (searched for run folders)")
      ->required();
  report_cmd->add_option("--out", report.out, "output folder (default reports/)");
  report_cmd->add_option("--baseline", report.baseline,
                         "algorithm (or group label) compared against every other");
  report_cmd->add_option("--reps", report.reps, "bootstrap resamples")->check(CLI::Range(100, 10'000'000));
  report_cmd->add_option("--seed", report.seed, "seed of the bootstrap resamples");
  report_cmd->add_option("--threshold", report.thresholds,
                         "TASK=VALUE: steps-to-solve threshold (overrides the built-in table)");
  report_cmd->add_option("--score-range", report.score_ranges,
                         "TASK=LO:HI: normalisation of final returns across tasks");
  report_cmd->add_flag("!--no-figures", report.figures, "write no PNG figures");
  report_cmd->add_option("--heatmap-step", report.heatmap_steps,
                         "env step of a coverage heat map (repeatable; default: the last "
                         "evaluation)")
      ->check(CLI::NonNegativeNumber);
  report_cmd->add_option("--groups", report.groups,
                         "only the runs of these groups (comma-separated): a run's logging.label "
                         "where it has one, else its algorithm")
      ->delimiter(',');
  report_cmd->add_flag("--copy-runs", report.copy_runs,
                       "copy each run's small files (config.json, eval.csv, summary.json, "
                       "diagnostics.jsonl) into OUT/runs/, so OUT alone regenerates the report");

  app::EvalArgs eval;
  CLI::App* eval_cmd =
      app.add_subcommand("eval", "Re-evaluate a run's trained policy (final model or checkpoint)");
  eval_cmd->add_option("--run", eval.model.run_dir, "run folder")->required();
  eval_cmd->add_flag("--allow-changed-model", eval.model.allow_changed_model,
                     "use the run's env.model_file even if it changed since training (warns)");
  eval_cmd->add_option("--checkpoint", eval.model.checkpoint,
                       "latest, or a checkpoint's path (default: the final model, else the newest "
                       "valid checkpoint)");
  eval_cmd->add_option("--episodes", eval.episodes, "episodes, 1 to 1000 (default: the run's)");
  eval_cmd->add_option("--threads", eval.threads, "worker threads (default: the run's)");
  eval_cmd->add_option("--seed", eval.seed, "seed of the evaluation episodes (default: the run's)");
  eval_cmd->add_option("--observations", eval.observations,
                       "CSV of observations (obs_dim numbers a row, no header): print their "
                       "evaluation actions as CSV instead of playing episodes");
  app::ModelArgs export_model;
  std::string out_path;
  app::RenderArgs render;
  CLI::App* render_cmd =
      app.add_subcommand("render", "Render a run's evaluation episodes to MP4 or PNG frames (offscreen)");
  render_cmd->add_option("--run", render.model.run_dir, "run folder")->required();
  render_cmd->add_option("--checkpoint", render.model.checkpoint,
                         "latest, or a checkpoint's path (default: the final model, else the newest "
                         "valid checkpoint)");
  render_cmd->add_flag("--allow-changed-model", render.model.allow_changed_model,
                       "use the run's env.model_file even if it changed since training (warns)");
  render_cmd->add_option("--episodes", render.episodes, "episodes, one tile each, 1 to 64 (default 1)");
  render_cmd->add_option("--seed", render.seed, "seed of the episodes (default: the run's, as pbac eval)");
  render_cmd->add_option("--out", render.out, "video file (.mp4) or a folder for PNG frames (ending in /); "
                         "default DIR/video.mp4");
  render_cmd->add_option("--width", render.width, "tile width in pixels (even; default 320)");
  render_cmd->add_option("--height", render.height, "tile height in pixels (even; default 240)");
  render_cmd->add_option("--camera", render.camera, "a camera of the model (default: tracking the body)");
  render_cmd->add_option("--fps", render.fps, "frames per second (default: the task's control rate)");
  CLI::App* export_cmd =
      app.add_subcommand("export", "Write a run's networks as safetensors (for PyTorch)");
  export_cmd->add_option("--run", export_model.run_dir, "run folder")->required();
  export_cmd->add_flag("--allow-changed-model", export_model.allow_changed_model,
                       "use the run's env.model_file even if it changed since training (warns)");
  export_cmd->add_option("--checkpoint", export_model.checkpoint,
                         "latest, or a checkpoint's path (default: the final model, else the "
                         "newest valid checkpoint)");
  export_cmd->add_option("--out", out_path, "output file (default: DIR/model.safetensors)");

  // A file-size limit (ulimit -f) must fail the write (EFBIG, reported as a full disk: exit 4)
  // rather than kill the process with SIGXFSZ.
  std::signal(SIGXFSZ, SIG_IGN);
  // The first word that is not a global option names the subcommand: an unknown one is named,
  // with the list (CLI11 would only say that a subcommand is required).
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    if (word == "--log-level") {
      ++i;
      continue;
    }
    if (word.starts_with("-")) continue;
    std::vector<std::string> names;
    for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
      names.push_back(sub->get_name());
    }
    if (std::find(names.begin(), names.end(), word) == names.end()) {
      const std::string near = core::ClosestMatch(word, names);
      std::fprintf(stderr, "pbac: unknown subcommand '%s'%s; the subcommands are %s\n", word.c_str(),
                   near.empty() ? "" : fmt::format(" (did you mean {}?)", near).c_str(),
                   core::JoinComma(names).c_str());
      return core::ExitCode(core::ErrorKind::kUsage);
    }
    break;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    std::fprintf(stderr, "pbac: %s\n", e.what());
    return core::ExitCode(core::ErrorKind::kUsage);
  }
  try {
    core::InitLogging(core::ParseLogLevel(log_level));
    if (*envs_cmd) ListEnvs(as_json);
    if (*algorithms_cmd) ListAlgorithms(as_json);
    if (*rollout_cmd) Rollout(rollout);
    if (*train_cmd) {
      train.keys = train_cmd->remaining();
      return app::RunTrainCommand(train);
    }
    if (*sweep_cmd) {
      sweep.jobs_given = jobs_option->count() > 0;
      return app::RunSweepCommand(sweep);
    }
    if (*report_cmd) return app::RunReportCommand(report);
    if (*eval_cmd) return app::RunEvalCommand(eval);
    if (*export_cmd) return app::RunExportCommand(export_model, out_path);
    if (*render_cmd) return app::RunRenderCommand(render);
  } catch (const core::Error& e) {
    std::fprintf(stderr, "pbac: %s\n", e.what());
    return e.exit_code();
  } catch (const std::bad_alloc&) {
    // An allocation the estimate before the run did not foresee (or memory taken by others):
    // the machine's state, not a bug in pbac, so the I/O-class exit code, never "internal error".
    std::fprintf(stderr, "pbac: out of memory: an allocation failed; lower the run's sizes "
                 "(model.*_hidden_dim, model.num_critics, training.batch_size, "
                 "training.buffer_size, env.num_envs) or free memory\n");
    return core::ExitCode(core::ErrorKind::kIo);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pbac: internal error: %s\n", e.what());
    return core::ExitCode(core::ErrorKind::kInternal);
  }
  return 0;
}

}  // namespace
}  // namespace pbac

int main(int argc, char** argv) { return pbac::Main(argc, argv); }
