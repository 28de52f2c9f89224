// Meta-World v2 reach in the sparse goal-hidden setting (FuRL's reach-v2-goal-hidden).
// ../shared/spec/metaworld.md §2-§6; model vecenv/models/metaworld_sawyer_reach.xml (which includes
// the shared arm, metaworld_sawyer_arm.xml). Registry id: metaworld-reach. The arm's step,
// observation frame and settling are metaworld_sawyer.h's; what is reach's own is below.
//
// Scene: the arm and a free object "obj" (qpos[9..15]), nothing else the task moves.
// Object observation (§3): the object's xpos (3) and its quaternion (x, y, z, w) as scipy's
// Rotation.from_matrix(geom xmat).as_quat() computes it.
// Success (§5): |tcp - goal| <= 0.05 with tcp the midpoint of the sites rightEndEffector and
// leftEndEffector.
// Reset (§4.2): the settled state (the mocap's hand start (0, 0.6, 0.2)), then the object goes
// to its layout position with zero velocity (its orientation stays as the settling left it) and
// mj_forward runs, as Meta-World's set_state does.
// Goal hidden, layout drawn once per seed (§4.1): Meta-World draws the 6-d vector
// [object xyz, goal xyz] once, at construction, from the seed, and reuses it for every episode.
// Here each reset draws it from the stream (seed, kMetaWorldLayout, 0), where seed is that of
// the env's reset stream (VecEnvConfig::seed): every env of a run, training and evaluation
// (which use the same seed, as FuRL's evaluation env does for hidden tasks), and every episode
// get the same layout, and the per-env reset stream itself is not used. As in Meta-World the
// vector is drawn uniformly from obj [(-0.1, 0.6, 0.02), (0.1, 0.7, 0.02)] and goal
// [(-0.1, 0.8, 0.05), (0.1, 0.9, 0.3)] and redrawn while the object-goal distance in xy is
// < 0.15. Per-seed values cannot equal Meta-World's (numpy's global MT19937 and a commit-dependent
// number of draws, §4.2), only their distribution.
// Per-env state: the arm's (metaworld_sawyer.h), with userdata[3..5] the object's start position.
#include <array>
#include <cmath>
#include <string>

#include "core/error.h"
#include "core/rng.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"
#include "vecenv/reward_terms.h"
#include "vecenv/tasks/metaworld_sawyer.h"

namespace pbac::vecenv {
namespace {

using metaworld::kUserGoal;
using metaworld::kUserSize;

constexpr int kNq = 16, kNv = 15, kNu = 2;
constexpr int kObjQpos = metaworld::kObjectQpos, kObjQvel = 9;  // the free joint's first qpos / qvel
constexpr int kUserObjStart = metaworld::kUserTask;

constexpr std::array<double, 3> kHandInit = {0.0, 0.6, 0.2};
constexpr double kSuccessDistance = 0.05;  // |tcp - goal| (reach's evaluate_state)
// The goal space (the observation's bounds on the goal when it is observable).
constexpr std::array<double, 3> kGoalLow = {-0.1, 0.8, 0.05}, kGoalHigh = {0.1, 0.9, 0.3};

// The random reset space: [object xyz, goal xyz].
constexpr std::array<double, 6> kLayoutLow = {-0.1, 0.6, 0.02, -0.1, 0.8, 0.05};
constexpr std::array<double, 6> kLayoutHigh = {0.1, 0.7, 0.02, 0.1, 0.9, 0.3};
constexpr double kMinObjGoalXY = 0.15;
constexpr uint64_t kLayoutStreamIndex = 0;  // metaworld-reach's number in kMetaWorldLayout
// A draw is rejected with probability well below 1/2, so this bound is never reached; it only
// keeps Reset finite by construction (the last draw would be kept).
constexpr int kMaxLayoutDraws = 1000;

struct Layout {
  std::array<double, 3> obj, goal;
};

Layout DrawLayout(uint64_t seed) {
  core::RngStream rng(seed, core::StreamPurpose::kMetaWorldLayout, kLayoutStreamIndex);
  std::array<double, 6> v{};
  for (int draw = 0; draw < kMaxLayoutDraws; ++draw) {
    for (int k = 0; k < 6; ++k) v[k] = rng.Uniform(kLayoutLow[k], kLayoutHigh[k]);
    const double dx = v[0] - v[3], dy = v[1] - v[4];
    if (std::sqrt(dx * dx + dy * dy) >= kMinObjGoalXY) break;
  }
  return {{v[0], v[1], v[2]}, {v[3], v[4], v[5]}};
}

// scipy.spatial.transform.Rotation.from_matrix(m).as_quat() for one 3x3 row-major matrix:
// the largest of (m00, m11, m22, trace) picks the formula (the first on ties, as numpy's
// argmax), then the 4-vector is divided by its norm; (x, y, z, w) order.
void ScipyQuatFromMatrix(const mjtNum* m, double* q) {
  const auto at = [m](int r, int c) { return m[3 * r + c]; };
  const double decision[4] = {at(0, 0), at(1, 1), at(2, 2), at(0, 0) + at(1, 1) + at(2, 2)};
  int choice = 0;
  for (int k = 1; k < 4; ++k) {
    if (decision[k] > decision[choice]) choice = k;
  }
  if (choice != 3) {
    const int i = choice, j = (i + 1) % 3, k = (j + 1) % 3;
    q[i] = 1.0 - decision[3] + 2.0 * at(i, i);
    q[j] = at(j, i) + at(i, j);
    q[k] = at(k, i) + at(i, k);
    q[3] = at(k, j) - at(j, k);
  } else {
    q[0] = at(2, 1) - at(1, 2);
    q[1] = at(0, 2) - at(2, 0);
    q[2] = at(1, 0) - at(0, 1);
    q[3] = 1.0 + decision[3];
  }
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (int k = 0; k < 4; ++k) q[k] /= norm;
}

class MetaWorldReach final : public metaworld::SawyerTask {
 public:
  MetaWorldReach(TaskSpec spec, ModelPtr model, const std::string& model_name,
                 const metaworld::SawyerSetting& setting)
      : SawyerTask(std::move(spec), std::move(model), model_name, kHandInit, setting, kGoalLow,
                   kGoalHigh) {
    const mjModel& m = this->model();
    obj_ = mj_name2id(&m, mjOBJ_BODY, "obj");
    obj_geom_ = mj_name2id(&m, mjOBJ_GEOM, "objGeom");
  }

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override {
    const mjModel& m = model();
    mj_resetData(&m, d);
    Restore(settled(), d);
    const Layout layout = DrawLayout(rng.key().seed);
    for (int k = 0; k < 3; ++k) {
      d->qpos[kObjQpos + k] = layout.obj[k];
      d->userdata[kUserObjStart + k] = layout.obj[k];
      d->userdata[kUserGoal + k] = layout.goal[k];
    }
    for (int k = 0; k < 6; ++k) d->qvel[kObjQvel + k] = 0.0;
    mj_forward(&m, d);
    ObserveReset(d, obs);
  }

 protected:
  void ObjectFrame(const mjData* d, double* object) const noexcept override {
    for (int k = 0; k < 3; ++k) object[k] = d->xpos[3 * obj_ + k];
    ScipyQuatFromMatrix(d->geom_xmat + 9 * obj_geom_, object + 3);
  }

  bool Success(const double* /*frame*/, const mjData* d) const noexcept override {
    return TcpToGoal(d) <= kSuccessDistance;
  }

  // reach's compute_reward: 10 tolerance(|tcp - goal|, [0, 0.05], margin |hand_init - goal|,
  // long tail).
  double DenseReward(const double* /*obs_frame*/, const mjData* d,
                     const float* /*action*/) const noexcept override {
    double margin_sq = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double e = kHandInit[k] - d->userdata[kUserGoal + k];
      margin_sq += e * e;
    }
    return 10.0 * Tolerance(TcpToGoal(d), 0.0, kSuccessDistance,
                                       std::sqrt(margin_sq), Sigmoid::kLongTail);
  }

 private:
  double TcpToGoal(const mjData* d) const noexcept {
    const std::array<double, 3> tcp = TcpCenter(d);
    double sq = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double e = tcp[k] - d->userdata[kUserGoal + k];
      sq += e * e;
    }
    return std::sqrt(sq);
  }

  int obj_ = -1, obj_geom_ = -1;
};

}  // namespace

std::shared_ptr<const Task> MakeMetaWorldReach(const TaskRequest& request) {
  const metaworld::SawyerSetting setting = metaworld::ResolveSawyerSetting(request);
  ModelPtr model = metaworld::LoadSawyerModel(request);
  const std::string name = TaskModelName(request);
  RequireModelDims(*model, name, kNq, kNv, kNu);
  for (const char* body : {"hand", "rightclaw", "leftclaw", "obj", "mocap"}) {
    RequireModelObject(*model, name, mjOBJ_BODY, body);
  }
  RequireModelObject(*model, name, mjOBJ_GEOM, "objGeom");
  RequireModelObject(*model, name, mjOBJ_SITE, "rightEndEffector");
  RequireModelObject(*model, name, mjOBJ_SITE, "leftEndEffector");
  const int obj_joint = RequireModelObject(*model, name, mjOBJ_JOINT, "objjoint");
  if (!metaworld::MocapWeldedToHand(*model) || model->jnt_type[obj_joint] != mjJNT_FREE ||
      model->jnt_qposadr[obj_joint] != kObjQpos || model->nuserdata < kUserSize) {
    core::Fail(core::ErrorKind::kInputData,
               "{} does not fit the task: it needs body 'mocap' to be a mocap body welded to "
               "'hand', the free joint 'objjoint' at qpos[{}] and nuserdata >= {}",
               name, kObjQpos, kUserSize);
  }
  metaworld::ResetMocapWelds(model);
  TaskSpec spec =
      metaworld::SawyerTaskSpec(std::string(request.id), "|tcp - goal| <= 0.05", setting, *model);
  return std::make_shared<MetaWorldReach>(std::move(spec), std::move(model), name, setting);
}

}  // namespace pbac::vecenv
