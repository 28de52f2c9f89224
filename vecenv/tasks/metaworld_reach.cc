// Meta-World v2 reach in the sparse goal-hidden setting (FuRL's reach-v2-goal-hidden).
// ../shared/spec/metaworld.md §2-§6; model vecenv/models/metaworld_sawyer_reach.xml (which includes
// the shared arm, metaworld_sawyer_arm.xml). Registry id:
// metaworld-reach.
//
// Step (§2): the action's first three values move the mocap target (the hand's welded pose) by
// 0.01 * a[k] per axis, clipped to the mocap box [(-0.5, 0.40, 0.05), (0.5, 1.0, 0.5)], with the
// orientation (1, 0, 1, 0) (MuJoCo normalises mocap quaternions in place); ctrl = (a3, -a3) on
// the two gripper servos (+1 closes); then 5 substeps, mj_rnePostConstraint and mj_forward
// (PostStep kRnePostConstraintForward). The displacement is computed in float32, as numpy does
// for the float32 actions Meta-World receives (float32 array * Python float stays float32), then
// added in double.
// Observation (§3), 39 floats: [frame(18), previous frame(18), goal(3)], frame = hand xpos (3:
// the origin of body "hand", Meta-World's get_endeff_pos, about 4.5 cm above the tcp), gripper
// opening clip(|xpos(rightclaw) - xpos(leftclaw)| / 0.1, 0, 1), object xpos (3), the
// object's quaternion (x, y, z, w) as scipy's Rotation.from_matrix(geom xmat).as_quat() computes
// it, 7 zeros (a second object's slot). The previous frame is the frame of the state the step
// started from (at a reset: the reset's own frame). Goal hidden: the goal part is 0. Both frames
// are clipped to the observation space (hand to [(-0.525, 0.348, -0.0525), (0.525, 1.025, 0.7)],
// gripper to [-1, 1]); a reset's observation is not clipped in Meta-World, but its values lie
// inside those bounds (the hand starts at about (0, 0.6, 0.19)), so the clip changes nothing.
// Reward (§5): success - 1, success = |tcp - goal| <= 0.05 with tcp the midpoint of the sites
// rightEndEffector and leftEndEffector; never terminated; 500 steps (VecEnv truncates).
// Reset (§4.2): mj_resetData, then 50 times (mocap to (0, 0.6, 0.2), orientation (1, 0, 1, 0),
// ctrl (-1, 1): open, 5 substeps, mj_rnePostConstraint): the same 250 substeps from the same
// state at every reset. They are run once when the task is built, and a reset restores the
// inputs of the next mj_step they leave (time, qpos, qvel, act, ctrl, qacc_warmstart, mocap pose),
// which gives the same bytes as running them (tested). Then the object goes to its layout
// position with zero velocity (its orientation stays as the settling left it) and mj_forward
// runs, as Meta-World's set_state does.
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
// Per-env state, all in mjData fields a checkpoint keeps: mocap_pos (the hand target, moved every
// step), userdata[0..2] the goal, userdata[3..5] the object's start position, userdata[6..23] the
// frame of the state the current step started from (written by ApplyTaskAction before the
// physics, shown as the observation's previous frame).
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
extern const unsigned char metaworld_sawyer_reach_xml[];
extern const std::size_t metaworld_sawyer_reach_xml_size;
extern const unsigned char metaworld_sawyer_arm_xml[];
extern const std::size_t metaworld_sawyer_arm_xml_size;
}  // namespace models

namespace {

constexpr char kModelFile[] = "metaworld_sawyer_reach.xml";
constexpr int kObsDim = 39, kActDim = 4, kFrameDim = 18;
constexpr int kFrameSkip = 5;
constexpr int kMaxEpisodeSteps = 500;
constexpr int kNq = 16, kNv = 15, kNu = 2;
constexpr int kObjQpos = 9, kObjQvel = 9;  // the free joint's first qpos / qvel index

// userdata layout (see the file comment).
constexpr int kUserGoal = 0, kUserObjStart = 3, kUserPrevFrame = 6;
constexpr int kUserSize = kUserPrevFrame + kFrameDim;  // 24

constexpr float kActionScale = 0.01f;  // metres of mocap displacement per unit action
constexpr std::array<double, 3> kMocapLow = {-0.5, 0.40, 0.05}, kMocapHigh = {0.5, 1.0, 0.5};
constexpr std::array<double, 4> kMocapQuat = {1.0, 0.0, 1.0, 0.0};
constexpr std::array<double, 3> kHandInit = {0.0, 0.6, 0.2};
constexpr int kSettleIterations = 50;  // x frame_skip substeps
constexpr std::array<double, 3> kHandObsLow = {-0.525, 0.348, -0.0525},
                                kHandObsHigh = {0.525, 1.025, 0.7};
constexpr double kGripperSpan = 0.1;       // fingers about 0.1 m apart when open
constexpr double kSuccessDistance = 0.05;  // |tcp - goal| (reach's evaluate_state)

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

// Meta-World's reset_mocap_welds: every weld's eq_data row becomes anchor 0, relative position
// 0, relative orientation identity, torquescale 1 (MuJoCo 2.2.2's 11-value layout). Without it
// the compiler's relative pose (the hand's pose at qpos0) would keep the hand offset from the
// mocap.
void ResetMocapWelds(mjModel* m) {
  static_assert(mjNEQDATA == 11, "the weld layout below is MuJoCo 2.2.2's");
  constexpr std::array<mjtNum, mjNEQDATA> kWeld = {0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1};
  if (m->nmocap == 0) return;
  for (int i = 0; i < m->neq; ++i) {
    if (m->eq_type[i] == mjEQ_WELD) std::copy(kWeld.begin(), kWeld.end(), m->eq_data + mjNEQDATA * i);
  }
}

class MetaWorldReach final : public MujocoTask {
 public:
  MetaWorldReach(TaskSpec spec, ModelPtr model, const std::string& model_name)
      : MujocoTask(std::move(spec), std::move(model), ActionMapping::kTask) {
    const mjModel& m = this->model();
    hand_ = mj_name2id(&m, mjOBJ_BODY, "hand");
    right_claw_ = mj_name2id(&m, mjOBJ_BODY, "rightclaw");
    left_claw_ = mj_name2id(&m, mjOBJ_BODY, "leftclaw");
    obj_ = mj_name2id(&m, mjOBJ_BODY, "obj");
    obj_geom_ = mj_name2id(&m, mjOBJ_GEOM, "objGeom");
    right_tip_ = mj_name2id(&m, mjOBJ_SITE, "rightEndEffector");
    left_tip_ = mj_name2id(&m, mjOBJ_SITE, "leftEndEffector");
    mocap_ = m.body_mocapid[mj_name2id(&m, mjOBJ_BODY, "mocap")];
    Settle(model_name);
  }

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override {
    const mjModel& m = model();
    mj_resetData(&m, d);
    d->time = settled_time_;
    std::copy(settled_qpos_.begin(), settled_qpos_.end(), d->qpos);
    std::copy(settled_qvel_.begin(), settled_qvel_.end(), d->qvel);
    std::copy(settled_act_.begin(), settled_act_.end(), d->act);
    std::copy(settled_ctrl_.begin(), settled_ctrl_.end(), d->ctrl);
    std::copy(settled_warmstart_.begin(), settled_warmstart_.end(), d->qacc_warmstart);
    std::copy(settled_mocap_.begin(), settled_mocap_.begin() + 3, d->mocap_pos + 3 * mocap_);
    std::copy(settled_mocap_.begin() + 3, settled_mocap_.end(), d->mocap_quat + 4 * mocap_);
    const Layout layout = DrawLayout(rng.key().seed);
    for (int k = 0; k < 3; ++k) {
      d->qpos[kObjQpos + k] = layout.obj[k];
      d->userdata[kUserObjStart + k] = layout.obj[k];
      d->userdata[kUserGoal + k] = layout.goal[k];
    }
    for (int k = 0; k < 6; ++k) d->qvel[kObjQvel + k] = 0.0;
    mj_forward(&m, d);
    double* frame = d->userdata + kUserPrevFrame;
    Frame(d, frame);
    Observe(frame, frame, obs);
  }

  StepOutcome AfterStep(const mjData* d, const PreStep& /*pre*/, const float* /*action*/,
                        float* obs) const noexcept override {
    double frame[kFrameDim];
    Frame(d, frame);
    Observe(frame, d->userdata + kUserPrevFrame, obs);
    return {Success(d) ? 0.0 : -1.0, false, false};
  }

 protected:
  void ApplyTaskAction(mjData* d, const float* action) const noexcept override {
    Frame(d, d->userdata + kUserPrevFrame);  // the state the action was chosen from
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
  // The 250 settling substeps of every reset, from mj_resetData; throws core::Error(kInputData)
  // if they fault (only a user's model can).
  void Settle(const std::string& model_name) {
    const mjModel& m = model();
    DataPtr d = MakeData(m);
    mj_resetData(&m, d.get());
    for (int i = 0; i < kSettleIterations; ++i) {
      std::copy(kHandInit.begin(), kHandInit.end(), d->mocap_pos + 3 * mocap_);
      std::copy(kMocapQuat.begin(), kMocapQuat.end(), d->mocap_quat + 4 * mocap_);
      d->ctrl[0] = -1.0;
      d->ctrl[1] = 1.0;
      for (int k = 0; k < kFrameSkip; ++k) mj_step(&m, d.get());
      mj_rnePostConstraint(&m, d.get());
      if (PhysicsFaultWarnings(*d) != 0) {
        core::Fail(core::ErrorKind::kInputData,
                   "model {} diverges: physics fault in the reset's settling steps", model_name);
      }
    }
    settled_time_ = d->time;
    settled_qpos_.assign(d->qpos, d->qpos + m.nq);
    settled_qvel_.assign(d->qvel, d->qvel + m.nv);
    settled_act_.assign(d->act, d->act + m.na);
    settled_ctrl_.assign(d->ctrl, d->ctrl + m.nu);
    settled_warmstart_.assign(d->qacc_warmstart, d->qacc_warmstart + m.nv);
    settled_mocap_.assign(d->mocap_pos + 3 * mocap_, d->mocap_pos + 3 * mocap_ + 3);
    settled_mocap_.insert(settled_mocap_.end(), d->mocap_quat + 4 * mocap_,
                          d->mocap_quat + 4 * mocap_ + 4);
  }

  // One frame of the observation, unclipped, from d's current kinematics.
  void Frame(const mjData* d, double* f) const noexcept {
    for (int k = 0; k < 3; ++k) f[k] = d->xpos[3 * hand_ + k];
    double sq = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double g = d->xpos[3 * right_claw_ + k] - d->xpos[3 * left_claw_ + k];
      sq += g * g;
    }
    f[3] = std::clamp(std::sqrt(sq) / kGripperSpan, 0.0, 1.0);
    for (int k = 0; k < 3; ++k) f[4 + k] = d->xpos[3 * obj_ + k];
    ScipyQuatFromMatrix(d->geom_xmat + 9 * obj_geom_, f + 7);
    std::fill(f + 11, f + kFrameDim, 0.0);
  }

  static double ClipFrameValue(int i, double v) {
    if (i < 3) return std::clamp(v, kHandObsLow[i], kHandObsHigh[i]);
    if (i == 3) return std::clamp(v, -1.0, 1.0);
    return v;  // the object's entries are unbounded
  }

  static void Observe(const double* frame, const double* previous, float* obs) {
    for (int i = 0; i < kFrameDim; ++i) {
      obs[i] = static_cast<float>(ClipFrameValue(i, frame[i]));
      obs[kFrameDim + i] = static_cast<float>(ClipFrameValue(i, previous[i]));
    }
    for (int i = 2 * kFrameDim; i < kObsDim; ++i) obs[i] = 0.0f;  // the goal, hidden
  }

  bool Success(const mjData* d) const {
    double sq = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double tcp = (d->site_xpos[3 * right_tip_ + k] + d->site_xpos[3 * left_tip_ + k]) / 2.0;
      const double e = tcp - d->userdata[kUserGoal + k];
      sq += e * e;
    }
    return std::sqrt(sq) <= kSuccessDistance;
  }

  int hand_ = -1, right_claw_ = -1, left_claw_ = -1, obj_ = -1, obj_geom_ = -1;
  int right_tip_ = -1, left_tip_ = -1, mocap_ = -1;
  double settled_time_ = 0.0;
  std::vector<double> settled_qpos_, settled_qvel_, settled_act_, settled_ctrl_,
      settled_warmstart_, settled_mocap_;
};

}  // namespace

std::shared_ptr<const Task> MakeMetaWorldReach(const TaskRequest& request) {
  RequireNoTaskOptions(request);
  // The model includes the shared arm (vecenv/models/metaworld_sawyer_arm.xml).
  const ModelText arm[] = {{"metaworld_sawyer_arm.xml",
                            {reinterpret_cast<const char*>(models::metaworld_sawyer_arm_xml),
                             models::metaworld_sawyer_arm_xml_size}}};
  ModelPtr model = LoadTaskModel(
      request, kModelFile,
      {reinterpret_cast<const char*>(models::metaworld_sawyer_reach_xml),
       models::metaworld_sawyer_reach_xml_size},
      arm);
  const std::string name = TaskModelName(request, kModelFile);
  RequireModelDims(*model, name, kNq, kNv, kNu);
  for (const char* body : {"hand", "rightclaw", "leftclaw", "obj", "mocap"}) {
    RequireModelObject(*model, name, mjOBJ_BODY, body);
  }
  RequireModelObject(*model, name, mjOBJ_GEOM, "objGeom");
  RequireModelObject(*model, name, mjOBJ_SITE, "rightEndEffector");
  RequireModelObject(*model, name, mjOBJ_SITE, "leftEndEffector");
  const int obj_joint = RequireModelObject(*model, name, mjOBJ_JOINT, "objjoint");
  const int hand = mj_name2id(model.get(), mjOBJ_BODY, "hand");
  const int mocap = mj_name2id(model.get(), mjOBJ_BODY, "mocap");
  bool welded = false;
  for (int i = 0; i < model->neq; ++i) {
    welded |= model->eq_type[i] == mjEQ_WELD && model->eq_obj1id[i] == mocap &&
              model->eq_obj2id[i] == hand;
  }
  if (model->body_mocapid[mocap] < 0 || !welded || model->jnt_type[obj_joint] != mjJNT_FREE ||
      model->jnt_qposadr[obj_joint] != kObjQpos || model->nuserdata < kUserSize) {
    core::Fail(core::ErrorKind::kInputData,
               "{} does not fit the task: it needs body 'mocap' to be a mocap body welded to "
               "'hand', the free joint 'objjoint' at qpos[{}] and nuserdata >= {}",
               name, kObjQpos, kUserSize);
  }
  // The model was just compiled and nothing else holds it yet: this is its last edit before
  // the task shares it read-only.
  ResetMocapWelds(const_cast<mjModel*>(model.get()));
  TaskSpec spec{.id = std::string(request.id),
                .reward_variant = "goal-hidden sparse (success - 1, |tcp - goal| <= 0.05)",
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
                .rewarded_above = -1.0};  // a success step has reward 0
  return std::make_shared<MetaWorldReach>(std::move(spec), std::move(model), name);
}

}  // namespace pbac::vecenv
