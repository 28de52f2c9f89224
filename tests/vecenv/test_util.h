// Helpers shared by the vecenv tests.
#pragma once

#include <algorithm>
#include <cmath>
#include <memory>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

#include "core/rng.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"

namespace pbac::vecenv::testing {

inline std::shared_ptr<const MujocoTask> MakeMujocoTask(std::string_view id,
                                                        const TaskOptions& options = {}) {
  auto task = std::dynamic_pointer_cast<const MujocoTask>(MakeTask(id, options));
  EXPECT_NE(task, nullptr) << id << " is not a MuJoCo task";
  return task;
}

inline mjData* DataOf(EnvInstance& env) {
  auto* mujoco_env = dynamic_cast<MujocoEnvInstance*>(&env);
  EXPECT_NE(mujoco_env, nullptr);
  return mujoco_env->data();
}

// The §14.2 fingerprint protocol: from qpos0 (plus the given hinge override), 10 env steps of the
// sinusoidal control ctrl_i = lo + (hi - lo)(0.5 + 0.5 sin(0.3 t + 1.7 i)).
struct Fingerprint {
  double qpos[3] = {0, 0, 0};
  double sum_abs_qpos = 0, sum_abs_qvel = 0, sum_cfrc_ext_sq = 0;
};

inline Fingerprint RunFingerprint(const MujocoTask& task, int override_qpos_index = -1,
                                  double override_value = 0.0, bool rne_post = false,
                                  bool step1 = false) {
  const mjModel& m = task.model();
  DataPtr d = MakeData(m);
  mj_resetData(&m, d.get());
  for (int i = 0; i < m.nq; ++i) d->qpos[i] = m.qpos0[i];
  if (override_qpos_index >= 0) d->qpos[override_qpos_index] = override_value;
  for (int i = 0; i < m.nv; ++i) d->qvel[i] = 0;
  mj_forward(&m, d.get());
  for (int t = 0; t < 10; ++t) {
    for (int i = 0; i < m.nu; ++i) {
      const double lo = m.actuator_ctrlrange[2 * i], hi = m.actuator_ctrlrange[2 * i + 1];
      d->ctrl[i] = lo + (hi - lo) * (0.5 + 0.5 * std::sin(0.3 * t + 1.7 * i));
    }
    for (int k = 0; k < task.spec().frame_skip; ++k) mj_step(&m, d.get());
    if (rne_post) mj_rnePostConstraint(&m, d.get());
    if (step1) mj_step1(&m, d.get());
  }
  Fingerprint f;
  for (int i = 0; i < std::min(3, m.nq); ++i) f.qpos[i] = d->qpos[i];
  for (int i = 0; i < m.nq; ++i) f.sum_abs_qpos += std::abs(d->qpos[i]);
  for (int i = 0; i < m.nv; ++i) f.sum_abs_qvel += std::abs(d->qvel[i]);
  for (int i = 6; i < 6 * m.nbody; ++i) f.sum_cfrc_ext_sq += d->cfrc_ext[i] * d->cfrc_ext[i];
  return f;
}

// The spec and model facts every task's test states (environments.md's tables for the task).
struct TaskFacts {
  int obs_dim = 0, act_dim = 0;
  double action_scale = 1.0;
  int frame_skip = 1;
  double timestep = 0;
  int max_episode_steps = 1000;
  PostStep post_step = PostStep::kNone;
  int nq = 0, nv = 0, nu = 0, nbody = 0;
  mjtIntegrator integrator = mjINT_EULER;
};
inline void ExpectTaskFacts(const MujocoTask& task, const TaskFacts& f) {
  const TaskSpec& s = task.spec();
  EXPECT_EQ(s.obs_dim, f.obs_dim);
  EXPECT_EQ(s.act_dim, f.act_dim);
  EXPECT_DOUBLE_EQ(s.action_scale, f.action_scale);
  EXPECT_EQ(s.frame_skip, f.frame_skip);
  EXPECT_DOUBLE_EQ(s.timestep, f.timestep);
  EXPECT_NEAR(s.dt(), f.timestep * f.frame_skip, 1e-15);
  EXPECT_EQ(s.max_episode_steps, f.max_episode_steps);
  EXPECT_EQ(s.post_step, f.post_step);
  const mjModel& m = task.model();
  EXPECT_EQ(m.nq, f.nq);
  EXPECT_EQ(m.nv, f.nv);
  EXPECT_EQ(m.nu, f.nu);
  EXPECT_EQ(m.nbody, f.nbody);
  EXPECT_EQ(m.opt.integrator, f.integrator);
}

// What a step should have produced, recomputed by a test from the MuJoCo state it reached.
struct ExpectedStep {
  std::vector<float> obs;
  double reward = 0;
  bool terminated = false;
};

// Steps `task` for `steps` env steps with actions U(-1, 1) from the test streams of seed 7,
// resetting after a termination and every `reset_every` steps (0: never), and checks every step
// against the state it reached: no physics fault, ctrl = action_scale · action (one control per
// actuator), the reward to 1e-9 relative, `terminated` and the observation exactly.
//   before(d) -> double   read from the state before each step (e.g. the torso's x)
//   expected(d, before, action) -> ExpectedStep
//   observe(d, step)      extra per-step checks or counts of the test's own
// Returns the number of terminations.
template <typename Before, typename Expected, typename Observe>
int CheckStepsAgainstState(const MujocoTask& task, int steps, Before&& before, Expected&& expected,
                           Observe&& observe, int reset_every = 0) {
  auto env = task.MakeInstance();
  mjData* d = DataOf(*env);
  const TaskSpec& spec = task.spec();
  core::RngStream reset_rng(7, core::StreamPurpose::kTest, 0);
  core::RngStream action_rng(7, core::StreamPurpose::kTest, 1);
  std::vector<float> obs(spec.obs_dim), action(spec.act_dim);
  env->Reset(reset_rng, obs.data());
  int terminations = 0;
  for (int t = 0; t < steps; ++t) {
    for (float& x : action) x = static_cast<float>(action_rng.Uniform(-1, 1));
    const double before_value = before(static_cast<const mjData*>(d));
    const StepOutcome out = env->Step(action.data(), obs.data());
    EXPECT_FALSE(out.physics_fault) << "step " << t;
    if (out.physics_fault) return terminations;
    for (int i = 0; i < spec.act_dim; ++i) {
      EXPECT_EQ(d->ctrl[i], spec.action_scale * double{action[i]}) << "step " << t;
    }
    observe(static_cast<const mjData*>(d), t);
    const ExpectedStep e = expected(static_cast<const mjData*>(d), before_value, action.data());
    EXPECT_NEAR(out.reward, e.reward, 1e-9 * (1 + std::abs(e.reward))) << "step " << t;
    EXPECT_EQ(out.terminated, e.terminated) << "step " << t;
    for (int i = 0; i < spec.obs_dim; ++i) {
      EXPECT_EQ(obs[i], e.obs[i]) << "step " << t << " obs " << i;
    }
    terminations += out.terminated;
    if (out.terminated || (reset_every > 0 && t % reset_every == reset_every - 1)) {
      env->Reset(reset_rng, obs.data());
    }
  }
  return terminations;
}

// The planar runners' (Hopper, Walker2d, HalfCheetah) rewards from the torso's x before the
// step and the state after it (environments.md §2.3, §3.3, §4.3, §7.1): dense, healthy bonus +
// Δx/dt − w·Σa²; position delay, 1[x >= c]·ẋ − w·Σa². `healthy_bonus` is paid while healthy.
inline double PlanarReward(const mjData* d, double x_before, const float* a, int act_dim,
                           bool delay, double c, double w, double healthy_bonus, double dt) {
  double sum_sq = 0;
  for (int i = 0; i < act_dim; ++i) sum_sq += double{a[i]} * a[i];
  if (delay) return (d->qpos[0] >= c ? d->qvel[0] : 0.0) - w * sum_sq;
  return healthy_bonus + (d->qpos[0] - x_before) / dt - w * sum_sq;
}

// The observation [qpos[1:nq], qvel] with the velocities clipped to ±clip (clip <= 0: as is).
inline std::vector<float> PlanarObservation(const mjData* d, int nq, int nv, double clip) {
  std::vector<float> obs;
  for (int i = 1; i < nq; ++i) obs.push_back(static_cast<float>(d->qpos[i]));
  for (int i = 0; i < nv; ++i) {
    obs.push_back(static_cast<float>(clip > 0 ? std::clamp(d->qvel[i], -clip, clip) : d->qvel[i]));
  }
  return obs;
}

inline double QposX(const mjData* d) { return d->qpos[0]; }

// The reset noise of `task` over `resets` resets from seed 3's test stream: mean and variance
// of each coordinate of [qpos − qpos0, qvel] (nq + nv of them), and the largest |noise| of each
// part. each_reset(d, obs, noise) runs after every reset: the test's own checks of the first
// observation, and the place to replace a coordinate read elsewhere (Ant's sampled quaternion,
// which the observation keeps as drawn).
struct ResetNoise {
  std::vector<double> mean, variance;
  double max_abs_qpos = 0, max_abs_qvel = 0;
};
template <typename EachReset>
ResetNoise MeasureResetNoise(const MujocoTask& task, int resets, EachReset&& each_reset) {
  auto env = task.MakeInstance();
  const mjData* d = DataOf(*env);
  const mjModel& m = task.model();
  core::RngStream rng(3, core::StreamPurpose::kTest, 0);
  const size_t n = size_t(m.nq) + size_t(m.nv);
  std::vector<double> sum(n), sum_sq(n), noise(n);
  std::vector<float> obs(task.spec().obs_dim);
  ResetNoise r;
  for (int reset = 0; reset < resets; ++reset) {
    env->Reset(rng, obs.data());
    EXPECT_EQ(d->time, 0.0);
    for (int i = 0; i < m.nq; ++i) noise[i] = d->qpos[i] - m.qpos0[i];
    for (int i = 0; i < m.nv; ++i) noise[m.nq + i] = d->qvel[i];
    each_reset(d, obs.data(), noise.data());
    for (size_t i = 0; i < n; ++i) {
      sum[i] += noise[i];
      sum_sq[i] += noise[i] * noise[i];
      double& max_abs = i < size_t(m.nq) ? r.max_abs_qpos : r.max_abs_qvel;
      max_abs = std::max(max_abs, std::abs(noise[i]));
    }
  }
  for (size_t i = 0; i < n; ++i) {
    r.mean.push_back(sum[i] / resets);
    r.variance.push_back(sum_sq[i] / resets - r.mean.back() * r.mean.back());
  }
  return r;
}

// Coordinates [begin, end) of a ResetNoise have mean 0 (within 5 standard errors) and the
// given variance (within 10 %), over `resets` draws.
inline void ExpectNoiseMoments(const ResetNoise& r, int begin, int end, double variance,
                               int resets) {
  for (int i = begin; i < end; ++i) {
    EXPECT_NEAR(r.mean[i], 0.0, 5 * std::sqrt(variance / resets)) << "coordinate " << i;
    EXPECT_NEAR(r.variance[i], variance, 0.1 * variance) << "coordinate " << i;
  }
}

// Index of a named body; fails the test if missing.
inline int BodyId(const mjModel& m, const char* name) {
  const int id = mj_name2id(&m, mjOBJ_BODY, name);
  EXPECT_GE(id, 0) << "no body " << name;
  return id;
}

}  // namespace pbac::vecenv::testing
