// dm_control ball_in_cup: catch (swing the tethered ball into the cup; 0/1 reward).
// ../shared/spec/environments.md §1.2, §10, §14. Registry id: ball_in_cup-catch.
#include <cmath>

#include "core/error.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"

namespace pbac::vecenv {
namespace {

constexpr int kObsDim = 8;
constexpr int kActDim = 2;
constexpr int kNSubSteps = 10;  // control timestep 0.02 s / physics timestep 0.002 s
// Ball joint values drawn at reset (joint offsets from the body's (0, 0, 0.2), so world z is
// in [0.4, 0.7]).
constexpr double kBallXMin = -0.2, kBallXMax = 0.2;
constexpr double kBallZMin = 0.2, kBallZMax = 0.5;
// dm_control repeats the draw until no contact, without a bound. Here the loop is bounded so a
// reset can never hang: after kMaxResetTries draws that all touched, the last sample is kept even
// though it has contacts. About 82% of the sampling box is contact-free (measured with MuJoCo
// 2.2.2: 17.6% of 200000 draws touched the cup), so 1000 touching draws in a row never happen in
// practice.
constexpr int kMaxResetTries = 1000;

class BallInCup final : public MujocoTask {
 public:
  BallInCup(TaskSpec spec, ModelPtr model) : MujocoTask(std::move(spec), std::move(model)) {
    const mjModel& m = this->model();
    ball_body_ = mj_name2id(&m, mjOBJ_BODY, "ball");
    target_site_ = mj_name2id(&m, mjOBJ_SITE, "target");
    ball_geom_ = mj_name2id(&m, mjOBJ_GEOM, "ball");
    PBAC_CHECK(ball_body_ >= 0 && target_site_ >= 0 && ball_geom_ >= 0,
               "ball_in_cup.xml lacks the ball body, the ball geom or the target site");
    // In-box half-widths: target half-sizes (x, z) minus the ball radius (§10.5).
    const double ball_radius = m.geom_size[3 * ball_geom_];
    half_x_ = m.site_size[3 * target_site_] - ball_radius;
    half_z_ = m.site_size[3 * target_site_ + 2] - ball_radius;
  }

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override {
    const mjModel& m = model();
    mj_resetData(&m, d);  // cup at 0, qvel 0, ctrl 0
    for (int tries = 0; tries < kMaxResetTries; ++tries) {
      d->qpos[2] = rng.Uniform(kBallXMin, kBallXMax);
      d->qpos[3] = rng.Uniform(kBallZMin, kBallZMax);
      mj_forward(&m, d);
      if (d->ncon == 0) break;
    }
    Observe(d, obs);
  }

  StepOutcome AfterStep(const mjData* d, const PreStep& /*pre*/, const float* /*action*/,
                        float* obs) const noexcept override {
    Observe(d, obs);
    return {InTarget(d) ? 1.0 : 0.0, false, false};
  }

  // 1[ball centre strictly inside the target box shrunk by the ball radius], in world x and z.
  bool InTarget(const mjData* d) const noexcept {
    const double dx = d->site_xpos[3 * target_site_] - d->xpos[3 * ball_body_];
    const double dz = d->site_xpos[3 * target_site_ + 2] - d->xpos[3 * ball_body_ + 2];
    return std::abs(dx) < half_x_ && std::abs(dz) < half_z_;
  }

 private:
  // [cup_x, cup_z, ball_x, ball_z, and their velocities]
  static void Observe(const mjData* d, float* obs) {
    for (int i = 0; i < 4; ++i) obs[i] = static_cast<float>(d->qpos[i]);
    for (int i = 0; i < 4; ++i) obs[4 + i] = static_cast<float>(d->qvel[i]);
  }

  int ball_body_ = -1;
  int target_site_ = -1;
  int ball_geom_ = -1;
  double half_x_ = 0.0, half_z_ = 0.0;
};

}  // namespace

std::shared_ptr<const Task> MakeBallInCup(const TaskRequest& request) {
  RequireNoTaskOptions(request);
  ModelPtr model = LoadTaskModel(request);
  const std::string name = TaskModelName(request);
  RequireModelDims(*model, name, 4, 4, 2);
  const int ball = RequireModelObject(*model, name, mjOBJ_BODY, "ball");
  RequireModelObject(*model, name, mjOBJ_GEOM, "ball");
  RequireModelObject(*model, name, mjOBJ_SITE, "target");
  TaskSpec spec{.id = std::string(request.id),
                .reward_variant = "dmc catch (0/1, ball inside the cup)",
                .obs_dim = kObsDim,
                .act_dim = kActDim,
                .action_scale = 1.0,
                .frame_skip = kNSubSteps,
                .timestep = model->opt.timestep,
                .max_episode_steps = 1000,
                .post_step = PostStep::kStep1,
                .coverage = {.x = {.label = "ball x (m)", .source = CoverageAxis::Source::kBodyPos,
                                    .index = ball, .component = 0, .min = -0.6, .max = 0.6},
                             .y = {.label = "ball z (m)", .source = CoverageAxis::Source::kBodyPos,
                                    .index = ball, .component = 2, .min = 0, .max = 1.2}}};
  return std::make_shared<BallInCup>(std::move(spec), std::move(model));
}

}  // namespace pbac::vecenv
