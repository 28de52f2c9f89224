#include "bench/raw_physics.h"

#include <algorithm>

#include "core/error.h"

namespace pbac::bench {
namespace {

const vecenv::MujocoTask& RequireMujocoTask(const vecenv::VecEnv& envs) {
  const auto* task = dynamic_cast<const vecenv::MujocoTask*>(envs.task().get());
  if (task == nullptr) {
    core::Fail(core::ErrorKind::kUsage,
               "{} is not simulated by MuJoCo: there is no raw mj_step loop to compare with",
               envs.spec().id);
  }
  return *task;
}

}  // namespace

RawPhysicsLoop::RawPhysicsLoop(vecenv::VecEnv& envs)
    : envs_(envs), task_(RequireMujocoTask(envs)), act_dim_(envs.spec().act_dim) {
  for (int i = 0; i < envs.num_envs(); ++i) raw_.push_back(vecenv::MakeData(task_.model()));
}

bool RawPhysicsLoop::Supported(const vecenv::Task& task) {
  return dynamic_cast<const vecenv::MujocoTask*>(&task) != nullptr;
}

void RawPhysicsLoop::CopyStates() {
  const mjModel& m = task_.model();
  for (int i = 0; i < envs_.num_envs(); ++i) {
    const mjData& from = *static_cast<vecenv::MujocoEnvInstance&>(envs_.env(i)).data();
    mjData* to = raw_[i].get();
    to->time = from.time;
    std::copy_n(from.qpos, m.nq, to->qpos);
    std::copy_n(from.qvel, m.nv, to->qvel);
    std::copy_n(from.act, m.na, to->act);
    std::copy_n(from.qacc_warmstart, m.nv, to->qacc_warmstart);
  }
}

void RawPhysicsLoop::Step(core::ThreadPool& pool, const float* actions) {
  pool.ParallelFor(envs_.num_envs(), envs_.chunk_size(), [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      mjData* d = raw_[i].get();
      for (int j = 0; j < act_dim_; ++j) d->ctrl[j] = actions[i * act_dim_ + j];
      (void)task_.AdvancePhysics(d);  // a fault only ends the loop early, as in the env step
    }
  });
}

}  // namespace pbac::bench
