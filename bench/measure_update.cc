#include "bench/measure_update.h"

#include <algorithm>
#include <memory>

#include "agents/pbac.h"
#include "agents/replay_buffer.h"
#include "agents/train/provenance.h"
#include "agents/update_phases.h"
#include "bench/side_by_side.h"
#include "bench/update_floor.h"
#include "core/config.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/phase_timer.h"
#include "core/strings.h"
#include "vecenv/registry.h"
#include "vecenv/task.h"

namespace pbac::bench {
namespace {

// What `update` times: one agent update on a fixed batch, and the floor of the same shapes.
class UpdateSubject {
 public:
  virtual ~UpdateSubject() = default;
  virtual void Update(core::ThreadPool& pool, core::PhaseTimer* timer) = 0;
  virtual void Floor(core::ThreadPool& pool, core::PhaseTimer* timer) = 0;
  virtual double FloorFlops() const = 0;
};

class PbacSubject final : public UpdateSubject {
 public:
  PbacSubject(const agents::PbacConfig& config, int obs_dim, int act_dim)
      : agent_(config, obs_dim, act_dim, /*num_envs=*/1, /*max_eval_batch=*/1, /*seed=*/1),
        batch_(config.batch_size, obs_dim, act_dim),
        floor_(config, obs_dim, act_dim) {
    FillRandomBatch(batch_);
  }
  void Update(core::ThreadPool& pool, core::PhaseTimer* timer) override {
    last_loss_ = agent_.Update(pool, batch_, timer).critic_loss;
  }
  void Floor(core::ThreadPool& pool, core::PhaseTimer* timer) override { floor_.Run(pool, timer); }
  double FloorFlops() const override { return floor_.Flops(); }

 private:
  agents::Pbac agent_;
  agents::SampledBatch batch_;
  PbacUpdateFloor floor_;
  double last_loss_ = 0;
};

agents::PbacConfig PbacConfigFor(const UpdateRequest& r) {
  agents::PbacConfig c;  // the paper settings, then the request's shape
  c.num_critics = r.num_critics;
  c.batch_size = r.batch_size;
  c.actor_network.hidden_dim = r.width;
  c.critic_network.hidden_dim = r.width;
  return c;
}

// The one place agents are built.
std::unique_ptr<UpdateSubject> MakeUpdateSubject(const UpdateRequest& r, int obs_dim,
                                                 int act_dim) {
  if (r.agent == "pbac") {
    const agents::PbacConfig config = PbacConfigFor(r);
    config.Validate();
    return std::make_unique<PbacSubject>(config, obs_dim, act_dim);
  }
  ValidateUpdateRequest(r);  // names the known agents
  PBAC_CHECK(false, "agent {} is known but not built", r.agent);
  return nullptr;
}

}  // namespace

std::vector<std::string> KnownAgents() { return {"pbac"}; }

void ValidateUpdateRequest(const UpdateRequest& r) {
  const std::vector<std::string> known = KnownAgents();
  if (std::find(known.begin(), known.end(), r.agent) == known.end()) {
    const std::string closest = core::ClosestMatch(r.agent, known);
    core::Fail(core::ErrorKind::kUsage, "--agent = {}: unknown agent; known agents: {}{}", r.agent,
               core::JoinComma(known), closest.empty() ? "" : "; did you mean " + closest + "?");
  }
  core::RequireConfig(r.num_critics >= 2, "--num-critics", r.num_critics, "an integer >= 2");
  core::RequireConfig(r.batch_size >= 1, "--batch-size", r.batch_size, "an integer >= 1");
  core::RequireConfig(r.width >= 1, "--width", r.width, "an integer >= 1");
  core::ThreadPool::RequireValidThreadCount("--threads", r.threads);
  (void)vecenv::MakeTask(r.env);  // unknown ids name the closest one
}

nlohmann::json MeasureUpdate(const UpdateRequest& r, const MeasureOptions& options) {
  options.Validate();
  ValidateUpdateRequest(r);
  const auto task = vecenv::MakeTask(r.env);
  const int obs_dim = task->spec().obs_dim, act_dim = task->spec().act_dim;
  core::ThreadPool pool(r.threads);
  const std::unique_ptr<UpdateSubject> subject = MakeUpdateSubject(r, obs_dim, act_dim);
  core::PhaseTimer phases(agents::kUpdatePhaseNames), floor_phases(agents::kUpdatePhaseNames);
  auto update = [&] { subject->Update(pool, &phases); };
  auto floor = [&] { subject->Floor(pool, &floor_phases); };
  {
    SideBySide warmup;
    RunFor(options.warmup_s, 1, [&] { warmup.Time(update, floor); });
  }
  const int num_phases = phases.num_phases();
  std::vector<double> rate, floor_rate, ratio, gflops;
  std::vector<std::vector<double>> ms(num_phases), floor_ms(num_phases);
  int64_t iterations = 0;
  for (int rep = 0; rep < options.repetitions; ++rep) {
    phases.Reset();
    floor_phases.Reset();
    SideBySide timing;
    const int64_t n = RunFor(options.min_time_s, 3, [&] { timing.Time(update, floor); });
    iterations += n;
    rate.push_back(1 / timing.OursMedian());
    floor_rate.push_back(1 / timing.BaselineMedian());
    ratio.push_back(timing.OursMedian() / timing.BaselineMedian());
    gflops.push_back(subject->FloorFlops() / timing.OursMedian() * 1e-9);
    for (int p = 0; p < num_phases; ++p) {
      ms[p].push_back(phases.seconds(p) / static_cast<double>(n) * 1e3);
      floor_ms[p].push_back(floor_phases.seconds(p) / static_cast<double>(n) * 1e3);
    }
  }
  nlohmann::json phase_json = nlohmann::json::object(), floor_json = nlohmann::json::object();
  for (int p = 0; p < num_phases; ++p) {
    const std::string name(phases.name(p));
    phase_json[name] = Median(ms[p]);
    if (floor_phases.count(p) > 0) floor_json[name] = Median(floor_ms[p]);
  }
  return {{"bench", "update"},
          {"env", r.env},
          {"obs_dim", obs_dim},
          {"act_dim", act_dim},
          {"agent", r.agent},
          {"num_critics", r.num_critics},
          {"batch_size", r.batch_size},
          {"width", r.width},
          {"num_envs", nullptr},
          {"threads", r.threads},
          {"updates_per_step", nullptr},
          {"repetitions", options.repetitions},
          {"iterations", iterations},
          {"updates_per_s", ToJson(Summarize(rate))},
          {"floor_updates_per_s", ToJson(Summarize(floor_rate))},
          {"ratio_to_floor", ToJson(Summarize(ratio))},
          {"gflops", ToJson(Summarize(gflops))},
          {"phases", phase_json},
          {"floor_phases", floor_json},
          {"machine", train::Provenance(r.threads)}};
}

}  // namespace pbac::bench
