#include "bench/raw_physics.h"

#include <algorithm>
#include <array>
#include <iterator>

#include "core/error.h"

namespace pbac::bench {
namespace {

// VecEnv's limit on act_dim (its constructor refuses more), so a clipped action fits the stack.
constexpr int kMaxActDim = 64;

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
    : envs_(envs),
      task_(RequireMujocoTask(envs)),
      act_dim_(envs.spec().act_dim) {
  for (int i = 0; i < envs.num_envs(); ++i) {
    raw_.push_back(vecenv::MakeData(task_.model()));
    CopyState(i);
  }
}

bool RawPhysicsLoop::Supported(const vecenv::Task& task) {
  return dynamic_cast<const vecenv::MujocoTask*>(&task) != nullptr;
}

void RawPhysicsLoop::CopyState(int i) {
  const mjModel& m = task_.model();
  const mjData& from = *static_cast<vecenv::MujocoEnvInstance&>(envs_.env(i)).data();
  mjData* to = raw_[i].get();
  to->time = from.time;
  std::copy_n(from.qpos, m.nq, to->qpos);
  std::copy_n(from.qvel, m.nv, to->qvel);
  std::copy_n(from.act, m.na, to->act);
  std::copy_n(from.ctrl, m.nu, to->ctrl);
  std::copy_n(from.qacc_warmstart, m.nv, to->qacc_warmstart);
  std::copy_n(from.userdata, m.nuserdata, to->userdata);
  std::copy_n(from.mocap_pos, 3 * m.nmocap, to->mocap_pos);
  std::copy_n(from.mocap_quat, 4 * m.nmocap, to->mocap_quat);
  std::fill(std::begin(to->warning), std::end(to->warning), mjWarningStat{});
  if (task_.first_substep_is_step2()) {
    mj_forward(&m, to);
    std::copy_n(from.qacc_warmstart, m.nv, to->qacc_warmstart);  // the forward rewrote it
  }
}

void RawPhysicsLoop::FollowEpisodeEnds(const vecenv::StepOutput& out) {
  for (int i = 0; i < envs_.num_envs(); ++i) {
    if (out.terminated[i] || out.truncated[i]) CopyState(i);
  }
}

void RawPhysicsLoop::Step(core::ThreadPool& pool, const float* actions) {
  pool.ParallelFor(envs_.num_envs(), envs_.chunk_size(), [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      mjData* d = raw_[i].get();
      const float* a = &actions[i * act_dim_];
      std::array<float, kMaxActDim> clipped;
      for (int j = 0; j < act_dim_; ++j) clipped[j] = std::clamp(a[j], -1.0f, 1.0f);
      task_.ApplyAction(d, clipped.data());
      (void)task_.AdvancePhysics(d);  // a fault only ends the loop early, as in the env step
    }
  });
}

}  // namespace pbac::bench
