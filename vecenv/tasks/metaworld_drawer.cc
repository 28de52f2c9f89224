// Meta-World v2 drawer-close and drawer-open in the sparse goal-hidden setting (FuRL's
// drawer-close-v2-goal-hidden and drawer-open-v2-goal-hidden). ../shared/spec/metaworld.md
// §2-§6; model vecenv/models/metaworld_sawyer_drawer.xml (which includes the shared arm,
// metaworld_sawyer_arm.xml). Registry ids: metaworld-drawer-close (variant "close"),
// metaworld-drawer-open (variant "open"). The arm's step, observation frame and settling are
// reach's (vecenv/tasks/metaworld_reach.cc says how each was matched to Meta-World); what
// differs is below.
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
// Per-env state, all in mjData fields a checkpoint keeps: mocap_pos (the hand target and the
// drawer's base), userdata[0..2] the goal, userdata[3..5] the drawer's base position,
// userdata[6..23] the frame of the state the current step started from.
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/rng.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"

namespace pbac::vecenv {
namespace models {
extern const unsigned char metaworld_sawyer_drawer_xml[];
extern const std::size_t metaworld_sawyer_drawer_xml_size;
extern const unsigned char metaworld_sawyer_arm_xml[];
extern const std::size_t metaworld_sawyer_arm_xml_size;
}  // namespace models

namespace {

constexpr char kModelFile[] = "metaworld_sawyer_drawer.xml";
constexpr int kObsDim = 39, kActDim = 4, kFrameDim = 18;
constexpr int kFrameSkip = 5;
constexpr int kMaxEpisodeSteps = 500;
constexpr int kNq = 10, kNv = 10, kNu = 2;
constexpr int kSlideQpos = 9;  // goal_slidey

constexpr int kUserGoal = 0, kUserDrawer = 3, kUserPrevFrame = 6;
constexpr int kUserSize = kUserPrevFrame + kFrameDim;  // 24

constexpr float kActionScale = 0.01f;
constexpr std::array<double, 3> kMocapLow = {-0.5, 0.40, 0.05}, kMocapHigh = {0.5, 1.0, 0.5};
constexpr std::array<double, 4> kMocapQuat = {1.0, 0.0, 1.0, 0.0};
// float32 in Meta-World's drawer tasks: (0, 0.6f, 0.2f) widened to double.
constexpr std::array<double, 3> kHandInit = {0.0, static_cast<double>(0.6f),
                                             static_cast<double>(0.2f)};
constexpr int kSettleIterations = 50;
constexpr std::array<double, 3> kHandObsLow = {-0.525, 0.348, -0.0525},
                                kHandObsHigh = {0.525, 1.025, 0.7};
constexpr double kGripperSpan = 0.1;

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

// Meta-World's reset_mocap_welds (see metaworld_reach.cc).
void ResetMocapWelds(mjModel* m) {
  static_assert(mjNEQDATA == 11, "the weld layout below is MuJoCo 2.2.2's");
  constexpr std::array<mjtNum, mjNEQDATA> kWeld = {0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1};
  for (int i = 0; i < m->neq; ++i) {
    if (m->eq_type[i] == mjEQ_WELD) std::copy(kWeld.begin(), kWeld.end(), m->eq_data + mjNEQDATA * i);
  }
}

class MetaWorldDrawer final : public MujocoTask {
 public:
  MetaWorldDrawer(TaskSpec spec, ModelPtr model, const std::string& model_name, Variant variant)
      : MujocoTask(std::move(spec), std::move(model), ActionMapping::kTask),
        variant_(variant),
        constants_(ConstantsOf(variant)) {
    const mjModel& m = this->model();
    hand_ = mj_name2id(&m, mjOBJ_BODY, "hand");
    right_claw_ = mj_name2id(&m, mjOBJ_BODY, "rightclaw");
    left_claw_ = mj_name2id(&m, mjOBJ_BODY, "leftclaw");
    drawer_link_ = mj_name2id(&m, mjOBJ_BODY, "drawer_link");
    mocap_ = m.body_mocapid[mj_name2id(&m, mjOBJ_BODY, "mocap")];
    drawer_mocap_ = m.body_mocapid[mj_name2id(&m, mjOBJ_BODY, "drawer")];
    Settle(model_name);
  }

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override {
    const mjModel& m = model();
    const std::array<double, 3> drawer = DrawLayout(rng.key().seed, constants_.layout_stream_index);
    mj_resetData(&m, d);
    // close: the settled state; open: the state before the last settling substep.
    const Snapshot& s = variant_ == Variant::kClose ? settled_ : before_last_substep_;
    d->time = s.time;
    std::copy(s.qpos.begin(), s.qpos.end(), d->qpos);
    std::copy(s.qvel.begin(), s.qvel.end(), d->qvel);
    std::copy(s.act.begin(), s.act.end(), d->act);
    std::copy(s.ctrl.begin(), s.ctrl.end(), d->ctrl);
    std::copy(s.warmstart.begin(), s.warmstart.end(), d->qacc_warmstart);
    std::copy(s.mocap_pos.begin(), s.mocap_pos.end(), d->mocap_pos);
    std::copy(s.mocap_quat.begin(), s.mocap_quat.end(), d->mocap_quat);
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
    double* frame = d->userdata + kUserPrevFrame;
    Frame(d, frame);
    Observe(frame, frame, obs);
  }

  StepOutcome AfterStep(const mjData* d, const PreStep& /*pre*/, const float* /*action*/,
                        float* obs) const noexcept override {
    double frame[kFrameDim];
    Frame(d, frame);
    Observe(frame, d->userdata + kUserPrevFrame, obs);
    return {Success(frame, d) ? 0.0 : -1.0, false, false};
  }

 protected:
  void ApplyTaskAction(mjData* d, const float* action) const noexcept override {
    Frame(d, d->userdata + kUserPrevFrame);
    double* target = d->mocap_pos + 3 * mocap_;
    for (int k = 0; k < 3; ++k) {
      const float delta = action[k] * kActionScale;
      target[k] = std::clamp(target[k] + static_cast<double>(delta), kMocapLow[k], kMocapHigh[k]);
    }
    std::copy(kMocapQuat.begin(), kMocapQuat.end(), d->mocap_quat + 4 * mocap_);
    d->ctrl[0] = action[3];
    d->ctrl[1] = -action[3];
  }

 private:
  // The inputs of one mj_step.
  struct Snapshot {
    double time = 0.0;
    std::vector<double> qpos, qvel, act, ctrl, warmstart, mocap_pos, mocap_quat;
  };

  static Snapshot Take(const mjModel& m, const mjData& d) {
    return {d.time,
            {d.qpos, d.qpos + m.nq},
            {d.qvel, d.qvel + m.nv},
            {d.act, d.act + m.na},
            {d.ctrl, d.ctrl + m.nu},
            {d.qacc_warmstart, d.qacc_warmstart + m.nv},
            {d.mocap_pos, d.mocap_pos + 3 * m.nmocap},
            {d.mocap_quat, d.mocap_quat + 4 * m.nmocap}};
  }

  // The 250 settling substeps of every reset, from mj_resetData, with the drawer where the model
  // puts it (the layout does not change them, see the file comment).
  void Settle(const std::string& model_name) {
    const mjModel& m = model();
    DataPtr d = MakeData(m);
    mj_resetData(&m, d.get());
    for (int i = 0; i < kSettleIterations; ++i) {
      std::copy(kHandInit.begin(), kHandInit.end(), d->mocap_pos + 3 * mocap_);
      std::copy(kMocapQuat.begin(), kMocapQuat.end(), d->mocap_quat + 4 * mocap_);
      d->ctrl[0] = -1.0;
      d->ctrl[1] = 1.0;
      for (int k = 0; k < kFrameSkip; ++k) {
        if (i == kSettleIterations - 1 && k == kFrameSkip - 1) before_last_substep_ = Take(m, *d);
        mj_step(&m, d.get());
      }
      mj_rnePostConstraint(&m, d.get());
      if (PhysicsFaultWarnings(*d) != 0) {
        core::Fail(core::ErrorKind::kInputData,
                   "model {} diverges: physics fault in the reset's settling steps", model_name);
      }
    }
    settled_ = Take(m, *d);
  }

  void Frame(const mjData* d, double* f) const noexcept {
    for (int k = 0; k < 3; ++k) f[k] = d->xpos[3 * hand_ + k];
    double sq = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double g = d->xpos[3 * right_claw_ + k] - d->xpos[3 * left_claw_ + k];
      sq += g * g;
    }
    f[3] = std::clamp(std::sqrt(sq) / kGripperSpan, 0.0, 1.0);
    for (int k = 0; k < 3; ++k) f[4 + k] = d->xpos[3 * drawer_link_ + k] + constants_.object_offset[k];
    for (int k = 0; k < 4; ++k) {
      f[7 + k] = variant_ == Variant::kOpen ? d->xquat[4 * drawer_link_ + k] : 0.0;
    }
    std::fill(f + 11, f + kFrameDim, 0.0);
  }

  static double ClipFrameValue(int i, double v) {
    if (i < 3) return std::clamp(v, kHandObsLow[i], kHandObsHigh[i]);
    if (i == 3) return std::clamp(v, -1.0, 1.0);
    return v;
  }

  static void Observe(const double* frame, const double* previous, float* obs) {
    for (int i = 0; i < kFrameDim; ++i) {
      obs[i] = static_cast<float>(ClipFrameValue(i, frame[i]));
      obs[kFrameDim + i] = static_cast<float>(ClipFrameValue(i, previous[i]));
    }
    for (int i = 2 * kFrameDim; i < kObsDim; ++i) obs[i] = 0.0f;
  }

  // Meta-World reads the object from the (clipped, float64) observation; the object's entries
  // are not clipped, so the frame's values are the same.
  bool Success(const double* frame, const mjData* d) const {
    double sq = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double e = frame[4 + k] - d->userdata[kUserGoal + k];
      sq += e * e;
    }
    return std::sqrt(sq) <= constants_.success_distance;
  }

  Variant variant_;
  const VariantConstants& constants_;
  int hand_ = -1, right_claw_ = -1, left_claw_ = -1, drawer_link_ = -1;
  int mocap_ = -1, drawer_mocap_ = -1;
  Snapshot settled_, before_last_substep_;
};

}  // namespace

std::shared_ptr<const Task> MakeMetaWorldDrawer(const TaskRequest& request) {
  RequireNoTaskOptions(request);
  PBAC_CHECK(request.variant == "close" || request.variant == "open",
             "metaworld drawer: unknown variant {}", request.variant);
  const Variant variant = request.variant == "close" ? Variant::kClose : Variant::kOpen;
  const ModelText arm[] = {{"metaworld_sawyer_arm.xml",
                            {reinterpret_cast<const char*>(models::metaworld_sawyer_arm_xml),
                             models::metaworld_sawyer_arm_xml_size}}};
  ModelPtr model = LoadTaskModel(
      request, kModelFile,
      {reinterpret_cast<const char*>(models::metaworld_sawyer_drawer_xml),
       models::metaworld_sawyer_drawer_xml_size},
      arm);
  const std::string name = TaskModelName(request, kModelFile);
  RequireModelDims(*model, name, kNq, kNv, kNu);
  for (const char* body : {"hand", "rightclaw", "leftclaw", "drawer_link", "mocap", "drawer"}) {
    RequireModelObject(*model, name, mjOBJ_BODY, body);
  }
  const int slide = RequireModelObject(*model, name, mjOBJ_JOINT, "goal_slidey");
  const int hand = mj_name2id(model.get(), mjOBJ_BODY, "hand");
  const int mocap = mj_name2id(model.get(), mjOBJ_BODY, "mocap");
  const int drawer = mj_name2id(model.get(), mjOBJ_BODY, "drawer");
  bool welded = false;
  for (int i = 0; i < model->neq; ++i) {
    welded |= model->eq_type[i] == mjEQ_WELD && model->eq_obj1id[i] == mocap &&
              model->eq_obj2id[i] == hand;
  }
  if (model->body_mocapid[mocap] < 0 || model->body_mocapid[drawer] < 0 || !welded ||
      model->jnt_type[slide] != mjJNT_SLIDE || model->jnt_qposadr[slide] != kSlideQpos ||
      model->nuserdata < kUserSize) {
    core::Fail(core::ErrorKind::kInputData,
               "{} does not fit the task: it needs bodies 'mocap' (welded to 'hand') and "
               "'drawer' to be mocap bodies, the slide 'goal_slidey' at qpos[{}] and "
               "nuserdata >= {}",
               name, kSlideQpos, kUserSize);
  }
  // The model was just compiled and nothing else holds it yet: its last edit before the task
  // shares it read-only.
  ResetMocapWelds(const_cast<mjModel*>(model.get()));
  TaskSpec spec{.id = std::string(request.id),
                .reward_variant = variant == Variant::kClose
                                      ? "goal-hidden sparse (success - 1, |handle - goal| <= 0.065)"
                                      : "goal-hidden sparse (success - 1, |handle - goal| <= 0.03)",
                .obs_dim = kObsDim,
                .act_dim = kActDim,
                .action_scale = 1.0,
                .frame_skip = kFrameSkip,
                .timestep = model->opt.timestep,
                .max_episode_steps = kMaxEpisodeSteps,
                .post_step = PostStep::kRnePostConstraintForward,
                .coverage = {.x = {.label = "hand x (m)",
                                   .source = CoverageAxis::Source::kBodyPos,
                                   .index = hand,
                                   .component = 0,
                                   .min = kMocapLow[0],
                                   .max = kMocapHigh[0]},
                             .y = {.label = "hand y (m)",
                                   .source = CoverageAxis::Source::kBodyPos,
                                   .index = hand,
                                   .component = 1,
                                   .min = kMocapLow[1],
                                   .max = kMocapHigh[1]}},
                .rewarded_above = -1.0};
  return std::make_shared<MetaWorldDrawer>(std::move(spec), std::move(model), name, variant);
}

}  // namespace pbac::vecenv
