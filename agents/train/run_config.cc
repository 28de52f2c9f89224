#include "agents/train/run_config.h"

#include "core/config.h"
#include "core/parallel.h"

namespace pbac::train {

void RunConfig::Validate() {
  trainer.seed = static_cast<uint64_t>(seed);
  if (!model_file.empty()) task_options.model_file = model_file;
  trainer.Validate();
  pbac.Validate();
  core::ThreadPool::RequireValidThreadCount("system.threads", threads);
  core::RequireConfig(pbac.batch_size <= trainer.buffer_size, "training.batch_size",
                      pbac.batch_size, "at most training.buffer_size");
}

void RegisterRunSettings(core::Settings& s, RunConfig& run) {
  agents::PbacConfig& p = run.pbac;
  TrainerConfig& t = run.trainer;
  // env
  s.AddString("env.name", &run.env_name, "task id (see `pbac envs`)").OneOf(vecenv::TaskIds());
  s.AddInt("env.num_envs", &t.num_envs, "parallel training envs").Range(1, 4096);
  s.AddOptionalDouble("env.delay", &run.task_options.delay,
                      "position-delay threshold c in metres (locomotion tasks)");
  s.AddOptionalDouble("env.ctrl_cost_weight", &run.task_options.ctrl_cost_weight,
                      "control-cost weight w (locomotion tasks)")
      .Min(0);
  s.AddString("env.model_file", &run.model_file,
              "MJCF file loaded in place of the task's built-in model (empty: built-in)");
  // training
  s.AddInt("training.max_steps", &t.total_timesteps, "env steps (transitions) in total").Min(1);
  s.AddInt("training.warmup_steps", &t.warmup_steps, "uniform-random steps before learning")
      .Min(0);
  s.AddDouble("training.updates_per_step", &t.updates_per_step,
              "gradient updates per env step (fractional allowed)")
      .Above(0)
      .Max(1000);
  s.AddInt("training.eval_frequency", &t.eval_frequency, "env steps between evaluations").Min(1);
  s.AddInt("training.eval_episodes", &t.eval_episodes, "episodes per evaluation").Range(1, 1000);
  s.AddInt("training.buffer_size", &t.buffer_size, "replay capacity (transitions)").Min(1);
  s.AddInt("training.batch_size", &p.batch_size, "minibatch size").Range(1, 65536);
  s.AddDouble("training.gamma", &p.gamma, "discount").Min(0).Below(1);
  s.AddDouble("training.tau", &p.tau, "Polyak rate of the target critics").Above(0).Max(1);
  // system
  s.AddInt("system.seed", &run.seed, "master seed").Min(0);
  s.AddInt("system.threads", &run.threads, "worker threads (including the main one)").Min(1);
  // logging
  s.AddString("logging.result_path", &run.result_path, "root folder of the run folders");
  s.AddInt("logging.log_every_updates", &run.log_every_updates,
           "updates between loss records in metrics.jsonl (0: none)")
      .Min(0);
  s.AddBool("logging.progress", &run.progress, "progress display on stderr");
  s.AddInt("logging.checkpoint_every", &run.checkpoint_every,
           "env steps between checkpoints in the run's checkpoints/ folder (0: only when stopped "
           "by a signal and at the end)")
      .Min(0);
  s.AddInt("logging.keep_checkpoints", &run.keep_checkpoints, "newest checkpoints kept")
      .Range(1, 1000);
  // model
  s.AddString("model.name", &run.model_name, "algorithm").OneOf({"pbac"});
  s.AddInt("model.num_critics", &p.num_critics, "K: critics and actor heads").Range(2, 1024);
  s.AddDouble("model.bootstrap_rate", &p.bootstrap_rate, "κ: mask-out probability").Range(0, 1);
  s.AddDouble("model.prior_variance", &p.prior_variance, "σ0²").Above(0);
  s.AddDouble("model.variance_clamp", &p.variance_clamp, "lower clamp of the ensemble variance")
      .Above(0);
  s.AddInt("model.posterior_sampling_rate", &p.posterior_sampling_rate,
           "policy steps between head resamples")
      .Min(1);
  s.AddDouble("model.actor_lr", &p.actor_lr, "actor Adam learning rate").Above(0);
  s.AddDouble("model.critic_lr", &p.critic_lr, "critic Adam learning rate").Above(0);
  s.AddDouble("model.alpha_lr", &p.alpha_lr, "log α Adam learning rate").Above(0);
  s.AddDouble("model.init_alpha", &p.init_alpha, "initial entropy temperature α").Above(0);
  s.AddBool("model.learn_alpha", &p.learn_alpha, "learn α towards the target entropy");
  s.AddOptionalDouble("model.target_entropy", &p.target_entropy,
                      "target entropy (default −act_dim)");
  for (auto [prefix, net] : {std::pair{"model.actor", &p.actor_network},
                             std::pair{"model.critic", &p.critic_network}}) {
    const std::string k(prefix);
    s.AddInt(k + "_hidden_dim", &net->hidden_dim, "hidden width").Range(1, 65536);
    s.AddInt(k + "_num_layers", &net->num_layers, "Linear layers").Range(1, 64);
    s.AddEnum(k + "_activation", &net->activation,
              {{"crelu", kernels::Activation::kCrelu}, {"relu", kernels::Activation::kRelu}},
              "hidden activation");
    s.AddBool(k + "_layer_norm", &net->layer_norm, "LayerNorm (no affine) before activations");
  }
  s.AddEnum("model.head_resample", &p.head_resample,
            {{"psr_and_episode", agents::HeadResample::kPsrAndEpisode},
             {"every_call", agents::HeadResample::kEveryCall}},
            "when the acting head is resampled (every_call = ObjectRL)");
  s.AddEnum("model.target_head", &p.target_head,
            {{"active", agents::TargetHead::kActive},
             {"fresh_uniform", agents::TargetHead::kFreshUniform}},
            "which head feeds the Bellman target (fresh_uniform = ObjectRL)");
  s.AddEnum("model.actor_loss", &p.actor_loss,
            {{"per_head_own_critic", agents::ActorLoss::kPerHeadOwnCritic},
             {"single_random_head_min_all", agents::ActorLoss::kSingleRandomHeadMinAll}},
            "actor objective (single_random_head_min_all = ObjectRL)");
  s.AddEnum("model.actor_kind", &p.actor_kind,
            {{"soft", agents::ActorKind::kSoft}, {"det", agents::ActorKind::kDeterministic}},
            "soft squashed-Gaussian or deterministic tanh heads (det = PAC)");
  s.AddEnum("model.eval_action", &p.eval_action,
            {{"mean_of_head_means", agents::EvalAction::kMeanOfHeadMeans},
             {"mean_of_one_sample_per_head", agents::EvalAction::kMeanOfOneSamplePerHead},
             {"mean_of_head_eval_actions", agents::EvalAction::kMeanOfHeadEvalActions}},
            "evaluation action: Bayesian model average of the heads");
  s.AddEnum("model.target_init", &p.target_init,
            {{"copy", agents::TargetInit::kCopy},
             {"independent", agents::TargetInit::kIndependent}},
            "target critics start as copies or independent nets (independent = PAC/ADR)");
  // CleanRL aliases
  s.AddAlias("env-id", "env.name");
  s.AddAlias("seed", "system.seed");
  s.AddAlias("total-timesteps", "training.max_steps");
  s.AddAlias("num-envs", "env.num_envs");
}

std::vector<std::string> FlagsFromConfigJson(const nlohmann::json& config) {
  std::vector<std::string> flags;
  auto add = [&](const std::string& key, const nlohmann::json& value) {
    std::string text;
    if (value.is_null()) {
      text = "none";
    } else if (value.is_string()) {
      text = value.get<std::string>();
    } else if (value.is_boolean()) {
      text = value.get<bool>() ? "true" : "false";
    } else {
      text = value.dump();
    }
    flags.push_back("--" + key + "=" + text);
  };
  for (const auto& [section, entries] : config.items()) {
    if (!entries.is_object()) {
      add(section, entries);
      continue;
    }
    for (const auto& [key, value] : entries.items()) add(section + "." + key, value);
  }
  return flags;
}

}  // namespace pbac::train
