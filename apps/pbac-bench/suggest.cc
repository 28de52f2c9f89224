#include "apps/pbac-bench/suggest.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <tuple>
#include <utility>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "provenance/provenance.h"
#include "apps/pbac-bench/report.h"
#include "bench/measure_env.h"
#include "bench/measure_update.h"
#include "core/config.h"
#include "core/error.h"
#include "core/parallel.h"
#include "vecenv/registry.h"

namespace pbac::app {
namespace {

using nlohmann::json;

constexpr int kCandidateK[] = {2, 5, 10};
constexpr int kCandidateEnvs[] = {1, 4, 16};
constexpr double kCandidateUpdatesPerStep[] = {1.0, 0.5, 0.25};

std::vector<int> CandidateThreads(const SuggestArgs& a) {
  if (!a.threads.empty()) return a.threads;
  const int cores = core::ThreadPool::HardwareConcurrency();
  std::vector<int> t;
  for (int n = 1; n < cores; n *= 2) t.push_back(n);
  t.push_back(cores);
  return t;
}

struct Candidate {
  int num_critics, num_envs, threads;
  double updates_per_step, env_s, update_s;
  double hours() const { return (env_s + update_s) / 3600; }
};

}  // namespace

int RunSuggest(const SuggestArgs& a) {
  if (!(std::isfinite(a.budget_hours) && a.budget_hours > 0)) {
    core::Fail(core::ErrorKind::kUsage,
               "--budget-hours = {}: expected a finite number of hours > 0", a.budget_hours);
  }
  core::RequireConfig(a.steps >= 1, "--steps", a.steps, "an integer >= 1");
  core::RequireConfig(a.batch_size >= 1, "--batch-size", a.batch_size, "an integer >= 1");
  core::RequireConfig(a.width >= 1, "--width", a.width, "an integer >= 1");
  a.measure.Validate();
  const std::vector<int> threads = CandidateThreads(a);
  for (int t : threads) core::ThreadPool::RequireValidThreadCount("--threads", t);
  (void)vecenv::MakeTask(a.env);

  // Measurements: env rates per (num_envs, threads), update rates per (K, threads).
  json measured_env = json::array(), measured_update = json::array();
  std::vector<Candidate> candidates;
  for (int t : threads) {
    if (!a.json) std::fprintf(stderr, "pbac-bench suggest: measuring at %d thread(s)\n", t);
    std::vector<std::pair<int, double>> env_rate, update_rate;
    for (int n : kCandidateEnvs) {
      const json p = bench::MeasureEnv({.env = a.env, .num_envs = n, .threads = t}, a.measure);
      env_rate.push_back({n, p["env_steps_per_s"]["median"].get<double>()});
      measured_env.push_back({{"num_envs", n}, {"threads", t}, {"env_steps_per_s", p["env_steps_per_s"]}});
    }
    for (int k : kCandidateK) {
      const json p = bench::MeasureUpdate(
          {.shape = {.agent = "pbac", .num_critics = k, .batch_size = a.batch_size, .width = a.width},
           .env = a.env,
           .threads = t},
          a.measure);
      update_rate.push_back({k, p["updates_per_s"]["median"].get<double>()});
      measured_update.push_back({{"num_critics", k}, {"batch_size", a.batch_size},
                                 {"width", a.width}, {"threads", t},
                                 {"updates_per_s", p["updates_per_s"]}});
    }
    const double n_steps = static_cast<double>(a.steps);
    for (auto [k, ur] : update_rate) {
      for (auto [n, er] : env_rate) {
        for (double u : kCandidateUpdatesPerStep) {
          candidates.push_back({k, n, t, u, n_steps / er, n_steps * u / ur});
        }
      }
    }
  }
  const Candidate* fastest = &*std::min_element(
      candidates.begin(), candidates.end(),
      [](const Candidate& x, const Candidate& y) { return x.hours() < y.hours(); });
  // Largest K, then most updates per step, then the fastest; within 2 % of the fastest, the
  // fewest envs and threads (closest to the paper's single env, cheapest machine).
  const Candidate* best = nullptr;
  for (const Candidate& c : candidates) {
    if (c.hours() > a.budget_hours) continue;
    auto key = [](const Candidate& x) { return std::make_tuple(x.num_critics, x.updates_per_step); };
    if (best == nullptr || key(c) > key(*best) || (key(c) == key(*best) && c.hours() < best->hours())) {
      best = &c;
    }
  }
  if (best != nullptr) {
    const Candidate* fastest_of_best = best;
    for (const Candidate& c : candidates) {
      if (c.num_critics != best->num_critics || c.updates_per_step != best->updates_per_step ||
          c.hours() > a.budget_hours || c.hours() > 1.02 * fastest_of_best->hours()) {
        continue;
      }
      if (std::make_pair(c.num_envs, c.threads) < std::make_pair(best->num_envs, best->threads)) {
        best = &c;
      }
    }
  }
  if (best == nullptr) {
    core::Fail(core::ErrorKind::kUsage,
               "--budget-hours = {}: {} steps of {} do not fit; the fastest measured setting "
               "(K = {}, batch {}, {} updates per step, {} envs, {} threads) needs {:.3g} hours",
               a.budget_hours, a.steps, a.env, fastest->num_critics, a.batch_size,
               fastest->updates_per_step, fastest->num_envs, fastest->threads, fastest->hours());
  }
  const std::string command = fmt::format(
      "pbac train --env-id {} --total-timesteps {} --model.num_critics {} --training.batch_size {} "
      "--model.actor_hidden_dim {} --model.critic_hidden_dim {} --training.updates_per_step {} "
      "--env.num_envs {} --system.threads {}",
      a.env, a.steps, best->num_critics, a.batch_size, a.width, a.width, best->updates_per_step,
      best->num_envs, best->threads);
  const json machine = provenance::Collect(best->threads);
  if (a.json) {
    std::cout << json{{"bench", "suggest"},
                      {"env", a.env},
                      {"steps", a.steps},
                      {"budget_hours", a.budget_hours},
                      {"measured_env", measured_env},
                      {"measured_update", measured_update},
                      {"recommendation",
                       {{"num_critics", best->num_critics},
                        {"batch_size", a.batch_size},
                        {"width", a.width},
                        {"updates_per_step", best->updates_per_step},
                        {"num_envs", best->num_envs},
                        {"threads", best->threads},
                        {"predicted_hours", best->hours()},
                        {"predicted_env_hours", best->env_s / 3600},
                        {"predicted_update_hours", best->update_s / 3600},
                        {"command", command}}},
                      {"machine", machine}}
                     .dump(2)
              << "\n";
    return 0;
  }
  std::cout << MachineText(machine) << "\nmeasured (median [min, max] over "
            << a.measure.repetitions << " repetitions):\n";
  for (const json& m : measured_env) {
    std::cout << fmt::format("  env    {:<18} num_envs {:>3}  threads {:>2}  {:>10.0f} env steps/s\n",
                             a.env, m["num_envs"].get<int>(), m["threads"].get<int>(),
                             m["env_steps_per_s"]["median"].get<double>());
  }
  for (const json& m : measured_update) {
    std::cout << fmt::format("  update pbac K {:>2} batch {:>4} width {:>4}  threads {:>2}  {:>10.1f} updates/s\n",
                             m["num_critics"].get<int>(), a.batch_size, a.width,
                             m["threads"].get<int>(), m["updates_per_s"]["median"].get<double>());
  }
  std::cout << fmt::format(
      "\nrecommended for {} steps of {} within {} h:\n"
      "  K = {} critics/heads, batch {}, width {}, {} updates per step, {} envs, {} threads\n"
      "  predicted {:.3g} h ({:.3g} h env + {:.3g} h updates; acting, replay and evaluation not "
      "included: check with `pbac-bench train`)\n"
      "  {}\n",
      a.steps, a.env, a.budget_hours, best->num_critics, a.batch_size, a.width,
      best->updates_per_step, best->num_envs, best->threads, best->hours(), best->env_s / 3600,
      best->update_s / 3600, command);
  return 0;
}

}  // namespace pbac::app
