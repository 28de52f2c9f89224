// Helpers shared by the vecenv tests.
#pragma once

#include <cmath>
#include <memory>
#include <string_view>

#include <gtest/gtest.h>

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

// Index of a named body; fails the test if missing.
inline int BodyId(const mjModel& m, const char* name) {
  const int id = mj_name2id(&m, mjOBJ_BODY, name);
  EXPECT_GE(id, 0) << "no body " << name;
  return id;
}

}  // namespace pbac::vecenv::testing
