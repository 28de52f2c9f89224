// Meta-World v2 drawer-close and drawer-open in the sparse goal-hidden setting (FuRL's
// drawer-close-v2-goal-hidden and drawer-open-v2-goal-hidden). ../shared/spec/metaworld.md
// §2-§6; model vecenv/models/metaworld_sawyer_drawer.xml (which includes the shared arm,
// metaworld_sawyer_arm.xml). Registry ids: metaworld-drawer-close (variant "close"),
// metaworld-drawer-open (variant "open"). The arm's step, observation frame and settling are
// metaworld_sawyer.h's; what is the drawer's own is below.
//
// Layout (§4.1, §4.3): the drawer's base position (x, 0.9, 0) with x uniform in [-0.1, 0.1],
// drawn once per seed from the stream (seed, kMetaWorldLayout, 1 for close / 2 for open), so
// every env, episode and evaluation of a run gets the same drawer. Meta-World writes it into the
// model's body_pos; here the body "drawer" is a mocap body (the model file says why that leaves
// contacts and dynamics unchanged) and the reset writes its mocap_pos, so one read-only mjModel
// serves every layout and every env keeps its own, in a field checkpoints keep. The goal is
// drawer + (0, -0.16, 0.09) for close, drawer + (0, -0.36, 0.09) for open.
// Reset: the hand's start (0, 0.6, 0.2) is stored as float32 in Meta-World (init_config), so the
// mocap goes to (0, 0.6f, 0.2f) in the 250 settling substeps. These do not touch the drawer (the
// hand stays 20 cm in front of it, and the drawer's slide is decoupled from the arm), so they are
// run once, when the task is built, and their result does not depend on the layout (tested).
// - close: the settled state, the drawer's slide qpos[9] = -0.15 (pulled out), then mj_forward:
//   Meta-World's _set_obj_xyz, a set_state, which keeps the settled velocities.
// - open: Meta-World places the drawer and observes without a forward, so the first
//   observation's hand and gripper entries are the kinematics of the last settling substep's
//   start state, one substep (2.5 ms) stale, while the drawer's entries are current (in the
//   goal-hidden steady state the model already held the layout during the settling). The reset
//   reproduces that exactly: it restores the inputs of the last settling substep, places the
//   drawer, and runs that substep (mj_step, mj_rnePostConstraint) again, so the data is bit for
//   bit what Meta-World's reset leaves, stale kinematics and solver warm start included.
// Observation (§3): frame = hand xpos, gripper opening, then the "object": xpos(drawer_link) +
// (0, -0.16, 0.05) and four zeros for close; xpos(drawer_link) + (0, -0.16, 0) and
// xquat(drawer_link) in MuJoCo's (w, x, y, z) order for open; then 7 zeros. Previous frame and
// hidden goal as in reach.
// Success (§5.1): close: |obj - goal| <= 0.065 (TARGET_RADIUS 0.05 + 0.015; the class's own
// _TARGET_RADIUS 0.04 is not the one evaluate_state reads), reached for q >= about -0.0315.
// open: |obj - goal| <= 0.03, i.e. |0.19 + q| <= 0.03: only at or past the slide's lower stop
// q = -0.16, reachable because the joint limit is soft (a pull holds q in [-0.22, -0.16]).
// Reward success - 1, never terminated, 500 steps.
// Per-env state: the arm's (metaworld_sawyer.h), with the drawer's base in its mocap_pos and in
// userdata[3..5].
#include <algorithm>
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

constexpr int kSlideQpos = metaworld::kObjectQpos;  // goal_slidey
constexpr int kUserDrawer = metaworld::kUserTask;

// float32 in Meta-World's drawer tasks: (0, 0.6f, 0.2f) widened to double.
constexpr std::array<double, 3> kHandInit = {0.0, static_cast<double>(0.6f),
                                             static_cast<double>(0.2f)};

constexpr double kDrawerXLow = -0.1, kDrawerXHigh = 0.1, kDrawerY = 0.9, kDrawerZ = 0.0;
constexpr double kPulledOut = -0.15;  // drawer-close's start (Meta-World's -maxDist)

enum class Variant { kClose, kOpen };

struct VariantConstants {
  uint64_t layout_stream_index;         // the task's number in kMetaWorldLayout
  std::array<double, 3> goal_offset;    // goal = drawer base + this
  std::array<double, 3> object_offset;  // observed object = xpos(drawer_link) + this
  double success_distance;
};

constexpr VariantConstants kClose = {1, {0.0, -0.16, 0.09}, {0.0, -0.16, 0.05}, 0.05 + 0.015};
constexpr VariantConstants kOpen = {2, {0.0, -0.36, 0.09}, {0.0, -0.16, 0.0}, 0.03};

const VariantConstants& ConstantsOf(Variant v) { return v == Variant::kClose ? kClose : kOpen; }

std::array<double, 3> DrawLayout(uint64_t seed, uint64_t stream_index) {
  core::RngStream rng(seed, core::StreamPurpose::kMetaWorldLayout, stream_index);
  return {rng.Uniform(kDrawerXLow, kDrawerXHigh), kDrawerY, kDrawerZ};
}

double Norm(const std::array<double, 3>& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

class MetaWorldDrawer final : public metaworld::SawyerTask {
 public:
  MetaWorldDrawer(TaskSpec spec, ModelPtr model, const std::string& model_name, Variant variant,
                  const metaworld::SawyerSetting& setting)
      : SawyerTask(std::move(spec), std::move(model), model_name, kHandInit, setting,
                   metaworld::kHandSpaceLow, metaworld::kHandSpaceHigh),
        variant_(variant),
        constants_(ConstantsOf(variant)) {
    const mjModel& m = this->model();
    drawer_link_ = mj_name2id(&m, mjOBJ_BODY, "drawer_link");
    drawer_mocap_ = m.body_mocapid[mj_name2id(&m, mjOBJ_BODY, "drawer")];
  }

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override {
    const mjModel& m = model();
    const std::array<double, 3> drawer = DrawLayout(rng.key().seed, constants_.layout_stream_index);
    mj_resetData(&m, d);
    // close: the settled state; open: the state before the last settling substep.
    Restore(variant_ == Variant::kClose ? settled() : before_last_settling_substep(), d);
    for (int k = 0; k < 3; ++k) {
      d->mocap_pos[3 * drawer_mocap_ + k] = drawer[k];
      d->userdata[kUserDrawer + k] = drawer[k];
      d->userdata[kUserGoal + k] = drawer[k] + constants_.goal_offset[k];
    }
    if (variant_ == Variant::kClose) {
      d->qpos[kSlideQpos] = kPulledOut;
      mj_forward(&m, d);
    } else {
      mj_step(&m, d);  // the last settling substep, replayed with the drawer in place
      mj_rnePostConstraint(&m, d);
    }
    ObserveReset(d, obs);
  }

 protected:
  void ObjectFrame(const mjData* d, double* object) const noexcept override {
    for (int k = 0; k < 3; ++k) {
      object[k] = d->xpos[3 * drawer_link_ + k] + constants_.object_offset[k];
    }
    for (int k = 0; k < 4; ++k) {
      object[3 + k] = variant_ == Variant::kOpen ? d->xquat[4 * drawer_link_ + k] : 0.0;
    }
  }

  // Meta-World reads the object from the (clipped, float64) observation; the object's entries
  // are not clipped, so the frame's values are the same.
  bool Success(const double* frame, const mjData* d) const noexcept override {
    double sq = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double e = frame[metaworld::kFrameObject + k] - d->userdata[kUserGoal + k];
      sq += e * e;
    }
    return std::sqrt(sq) <= constants_.success_distance;
  }

  double DenseReward(const double* obs_frame, const mjData* d,
                     const float* action) const noexcept override {
    return variant_ == Variant::kClose ? CloseReward(obs_frame, d, action)
                                       : OpenReward(obs_frame, d);
  }

 private:
  // drawer-close's compute_reward: obj = the observed handle, obj_init = the first
  // observation's, tcp; in place = tolerance(|obj - goal|, [0, 0.05], margin
  // | |obj_init - goal| - 0.05 |, long tail); reach = tolerance(|obj - tcp|, [0, 0.005], margin
  // | |obj_init - init_tcp| - 0.005 |, gaussian), Hamacher with clip(a3, 0, 1) (the fist
  // closed); 10 Hamacher(reach, in place), or 10 once |obj - goal| <= 0.065.
  double CloseReward(const double* obs_frame, const mjData* d, const float* action) const noexcept {
    constexpr double kTargetRadius = 0.05, kHandleReachRadius = 0.005;
    const std::array<double, 3> tcp = TcpCenter(d), obj_init = ResetObject(d);
    std::array<double, 3> obj_to_goal, obj_init_to_goal, obj_to_tcp, obj_init_to_tcp;
    for (int k = 0; k < 3; ++k) {
      const double obj = obs_frame[metaworld::kFrameObject + k], goal = d->userdata[kUserGoal + k];
      obj_to_goal[k] = obj - goal;
      obj_init_to_goal[k] = obj_init[k] - goal;
      obj_to_tcp[k] = obj - tcp[k];
      obj_init_to_tcp[k] = obj_init[k] - init_tcp()[k];
    }
    const double target_to_obj = Norm(obj_to_goal);
    const double in_place =
        Tolerance(target_to_obj, 0.0, kTargetRadius,
                             std::abs(Norm(obj_init_to_goal) - kTargetRadius),
                             Sigmoid::kLongTail);
    double reach = Tolerance(Norm(obj_to_tcp), 0.0, kHandleReachRadius,
                                        std::abs(Norm(obj_init_to_tcp) - kHandleReachRadius),
                                        Sigmoid::kGaussian);
    reach = metaworld::HamacherProduct(reach, std::clamp(static_cast<double>(action[3]), 0.0, 1.0));
    const double reward = target_to_obj <= kTargetRadius + 0.015
                              ? 1.0
                              : metaworld::HamacherProduct(reach, in_place);
    return 10.0 * reward;
  }

  // drawer-open's compute_reward: gripper = the observed (clipped) hand position, handle = the
  // observed handle; opening = tolerance(|handle - goal|, [0, 0.02], margin 0.2, long tail);
  // caging = tolerance(|(handle - gripper) s|, [0, 0.01], margin
  // |(goal + (0, 0.2, 0) - init_tcp) s|, long tail) with s = (3, 3, 1); 5 (caging + opening).
  double OpenReward(const double* obs_frame, const mjData* d) const noexcept {
    constexpr double kMaxDist = 0.2;
    constexpr std::array<double, 3> kScale = {3.0, 3.0, 1.0};
    std::array<double, 3> handle_error, gripper_error, gripper_error_init;
    for (int k = 0; k < 3; ++k) {
      const double handle = obs_frame[metaworld::kFrameObject + k];
      const double goal = d->userdata[kUserGoal + k];
      const double handle_init = goal + (k == 1 ? kMaxDist : 0.0);
      handle_error[k] = handle - goal;
      gripper_error[k] = (handle - obs_frame[k]) * kScale[k];
      gripper_error_init[k] = (handle_init - init_tcp()[k]) * kScale[k];
    }
    const double opening = Tolerance(Norm(handle_error), 0.0, 0.02, kMaxDist,
                                                Sigmoid::kLongTail);
    const double caging = Tolerance(Norm(gripper_error), 0.0, 0.01,
                                               Norm(gripper_error_init),
                                               Sigmoid::kLongTail);
    return 5.0 * (caging + opening);
  }

  Variant variant_;
  const VariantConstants& constants_;
  int drawer_link_ = -1, drawer_mocap_ = -1;
};

}  // namespace

std::shared_ptr<const Task> MakeMetaWorldDrawer(const TaskRequest& request) {
  const metaworld::SawyerSetting setting = metaworld::ResolveSawyerSetting(request);
  PBAC_CHECK(request.variant == "close" || request.variant == "open",
             "metaworld drawer: unknown variant {}", request.variant);
  const Variant variant = request.variant == "close" ? Variant::kClose : Variant::kOpen;
  ModelPtr model = metaworld::LoadSawyerModel(request);
  const std::string name = TaskModelName(request);
  metaworld::RequireSlideScene(*model, name, "drawer", "goal_slidey", {"drawer_link"}, {});
  metaworld::ResetMocapWelds(model);
  TaskSpec spec = metaworld::SawyerTaskSpec(
      std::string(request.id),
      variant == Variant::kClose ? "|handle - goal| <= 0.065" : "|handle - goal| <= 0.03",
      setting, *model);
  return std::make_shared<MetaWorldDrawer>(std::move(spec), std::move(model), name, variant,
                                           setting);
}

}  // namespace pbac::vecenv
