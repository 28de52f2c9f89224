// Gymnasium Pendulum-v1: analytic dynamics, no MuJoCo. Registry id: pendulum.
// (Farama-Foundation/Gymnasium: gymnasium/envs/classic_control/pendulum.py, defaults g = 10.)
//
//   u = action_scale · a, a in [−1, 1], action_scale = max torque = 2
//   reward = −(norm(θ)² + 0.1 θ̇² + 0.001 u²)   from the state before the update,
//            norm(θ) = ((θ + π) mod 2π) − π in [−π, π) (Python's modulo)
//   θ̇ ← clip(θ̇ + (3g/(2l) sin θ + 3/(m l²) u) dt, −8, 8);  θ ← θ + θ̇ dt   (semi-implicit Euler)
//   observation [cos θ, sin θ, θ̇] after the update; reset θ ~ U(−π, π), θ̇ ~ U(−1, 1).
// θ is kept unnormalised in double, as Gymnasium does. Never terminates; VecEnv truncates at 200.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

#include "core/error.h"
#include "vecenv/registry.h"
#include "vecenv/task.h"

namespace pbac::vecenv {
namespace {

constexpr int kObsDim = 3;
constexpr int kActDim = 1;
constexpr double kGravity = 10.0, kMass = 1.0, kLength = 1.0;
constexpr double kDt = 0.05;
constexpr double kMaxSpeed = 8.0;
constexpr double kMaxTorque = 2.0;
constexpr double kPi = std::numbers::pi;

double NormalizeAngle(double x) {
  double r = std::fmod(x + kPi, 2.0 * kPi);
  if (r < 0) r += 2.0 * kPi;
  return r - kPi;
}

class PendulumEnv final : public EnvInstance {
 public:
  explicit PendulumEnv(double action_scale) : action_scale_(action_scale) {}

  void Reset(core::RngStream& rng, float* obs) noexcept override {
    theta_ = rng.Uniform(-kPi, kPi);
    theta_dot_ = rng.Uniform(-1.0, 1.0);
    Observe(obs);
  }

  StepOutcome Step(const float* action, float* obs) noexcept override {
    const double u = std::clamp(action_scale_ * action[0], -kMaxTorque, kMaxTorque);
    const double th = NormalizeAngle(theta_);
    const double cost = th * th + 0.1 * theta_dot_ * theta_dot_ + 0.001 * u * u;
    const double accel =
        3.0 * kGravity / (2.0 * kLength) * std::sin(theta_) + 3.0 / (kMass * kLength * kLength) * u;
    theta_dot_ = std::clamp(theta_dot_ + accel * kDt, -kMaxSpeed, kMaxSpeed);
    theta_ += theta_dot_ * kDt;
    Observe(obs);
    return {-cost, false, false};
  }

  // The whole state is (θ, θ̇).
  size_t state_bytes() const override { return 2 * sizeof(double); }
  void SaveState(std::span<std::byte> out) const override {
    PBAC_CHECK(out.size() == state_bytes(), "pendulum state is {} bytes", state_bytes());
    const double state[2] = {theta_, theta_dot_};
    std::memcpy(out.data(), state, sizeof state);
  }
  // (angle from upright wrapped into [-π, π), angular velocity).
  bool Project(float* xy) const noexcept override {
    const double a = std::remainder(theta_, 2.0 * std::numbers::pi);
    xy[0] = static_cast<float>(a >= std::numbers::pi ? a - 2.0 * std::numbers::pi : a);
    xy[1] = static_cast<float>(theta_dot_);
    return true;
  }
  bool LoadState(std::span<const std::byte> in, const core::StreamKey& /*reset_key*/) override {
    PBAC_CHECK(in.size() == state_bytes(), "pendulum state is {} bytes", state_bytes());
    double state[2];
    std::memcpy(state, in.data(), sizeof state);
    if (!std::isfinite(state[0]) || !std::isfinite(state[1])) {
      core::Fail(core::ErrorKind::kInputData, "pendulum: a saved env state is not finite");
    }
    theta_ = state[0];
    theta_dot_ = state[1];
    return true;
  }

 private:
  void Observe(float* obs) const {
    obs[0] = static_cast<float>(std::cos(theta_));
    obs[1] = static_cast<float>(std::sin(theta_));
    obs[2] = static_cast<float>(theta_dot_);
  }

  double action_scale_;
  double theta_ = 0.0, theta_dot_ = 0.0;
};

class Pendulum final : public Task {
 public:
  explicit Pendulum(TaskSpec spec) : Task(std::move(spec)) {}
  std::unique_ptr<EnvInstance> MakeInstance() const override {
    return std::make_unique<PendulumEnv>(spec().action_scale);
  }
  int64_t InstanceBytes() const override { return sizeof(PendulumEnv); }
};

}  // namespace

std::shared_ptr<const Task> MakePendulum(const TaskRequest& request) {
  RequireNoTaskOptions(request);
  if (request.options.model_file) {
    core::Fail(core::ErrorKind::kUsage,
               "env.model_file is set ({}), but env {} has no MuJoCo model to replace",
               *request.options.model_file, request.id);
  }
  TaskSpec spec{.id = std::string(request.id),
                .reward_variant = "gymnasium Pendulum-v1 -(th^2 + 0.1 thdot^2 + 0.001 u^2)",
                .obs_dim = kObsDim,
                .act_dim = kActDim,
                .action_scale = kMaxTorque,
                .frame_skip = 1,
                .timestep = kDt,
                .max_episode_steps = 200,
                .post_step = PostStep::kNone,
                // Read by PendulumEnv::Project (no MuJoCo state: the sources are unused).
                .coverage = {.x = {.label = "angle from upright (rad)",
                                   .min = -std::numbers::pi,
                                    .max = std::numbers::pi},
                             .y = {.label = "angular velocity (rad/s)",
                                   .min = -kMaxSpeed,
                                    .max = kMaxSpeed}}};
  return std::make_shared<Pendulum>(std::move(spec));
}

}  // namespace pbac::vecenv
