// The Sawyer arm shared by the Meta-World tasks; see metaworld_sawyer.h.
#include "vecenv/tasks/metaworld_sawyer.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <fmt/format.h>

#include "core/error.h"

namespace pbac::vecenv {
namespace metaworld {
namespace {

constexpr float kActionScale = 0.01f;  // metres of mocap displacement per unit action
constexpr const std::array<double, 3>& kMocapLow = kHandSpaceLow;
constexpr const std::array<double, 3>& kMocapHigh = kHandSpaceHigh;
constexpr std::array<double, 4> kMocapQuat = {1.0, 0.0, 1.0, 0.0};
constexpr int kSettleIterations = 50;  // x kFrameSkip substeps
constexpr std::array<double, 3> kHandObsLow = {-0.525, 0.348, -0.0525},
                                kHandObsHigh = {0.525, 1.025, 0.7};
constexpr double kGripperSpan = 0.1;  // fingers about 0.1 m apart when open

StepInputs Take(const mjModel& m, const mjData& d) {
  return {d.time,
          {d.qpos, d.qpos + m.nq},
          {d.qvel, d.qvel + m.nv},
          {d.act, d.act + m.na},
          {d.ctrl, d.ctrl + m.nu},
          {d.qacc_warmstart, d.qacc_warmstart + m.nv},
          {d.mocap_pos, d.mocap_pos + 3 * m.nmocap},
          {d.mocap_quat, d.mocap_quat + 4 * m.nmocap}};
}

double ClipFrameValue(int i, double v) {
  if (i < 3) return std::clamp(v, kHandObsLow[i], kHandObsHigh[i]);
  if (i == 3) return std::clamp(v, -1.0, 1.0);
  return v;  // the object's entries are unbounded
}

}  // namespace

SawyerSetting ResolveSawyerSetting(const TaskRequest& request) {
  RequireNoLocomotionOptions(request);
  return {.goal_observable = request.options.goal_observable,
          .dense_reward = request.options.dense_reward};
}

double HamacherProduct(double a, double b) {
  const double denominator = a + b - a * b;
  return denominator > 0.0 ? a * b / denominator : 0.0;
}

ModelPtr LoadSawyerModel(const TaskRequest& request) {
  constexpr std::string_view kArm[] = {"metaworld_sawyer_arm.xml"};
  return LoadTaskModel(request, kArm);
}

bool MocapWeldedToHand(const mjModel& m) {
  const int hand = mj_name2id(&m, mjOBJ_BODY, "hand");
  const int mocap = mj_name2id(&m, mjOBJ_BODY, "mocap");
  bool welded = false;
  for (int i = 0; i < m.neq; ++i) {
    welded |= m.eq_type[i] == mjEQ_WELD && m.eq_obj1id[i] == mocap && m.eq_obj2id[i] == hand;
  }
  return m.body_mocapid[mocap] >= 0 && welded;
}

void RequireSlideScene(const mjModel& m, const std::string& name, const char* object_body,
                       const char* slide_joint, std::initializer_list<const char*> other_bodies,
                       std::initializer_list<const char*> sites) {
  RequireModelDims(m, name, kObjectQpos + 1, kObjectQpos + 1, 2);
  for (const char* body : {"hand", "rightclaw", "leftclaw", "mocap", object_body}) {
    RequireModelObject(m, name, mjOBJ_BODY, body);
  }
  for (const char* body : other_bodies) RequireModelObject(m, name, mjOBJ_BODY, body);
  for (const char* site : sites) RequireModelObject(m, name, mjOBJ_SITE, site);
  const int slide = RequireModelObject(m, name, mjOBJ_JOINT, slide_joint);
  if (!MocapWeldedToHand(m) || m.body_mocapid[mj_name2id(&m, mjOBJ_BODY, object_body)] < 0 ||
      m.jnt_type[slide] != mjJNT_SLIDE || m.jnt_qposadr[slide] != kObjectQpos ||
      m.nuserdata < kUserSize) {
    core::Fail(core::ErrorKind::kInputData,
               "{} does not fit the task: it needs bodies 'mocap' (welded to 'hand') and '{}' to "
               "be mocap bodies, the slide '{}' at qpos[{}] and nuserdata >= {}",
               name, object_body, slide_joint, kObjectQpos, kUserSize);
  }
}

void ResetMocapWelds(const ModelPtr& model) {
  static_assert(mjNEQDATA == 11, "the weld layout below is MuJoCo 2.2.2's");
  constexpr std::array<mjtNum, mjNEQDATA> kWeld = {0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1};
  mjModel* m = const_cast<mjModel*>(model.get());
  if (m->nmocap == 0) return;
  for (int i = 0; i < m->neq; ++i) {
    if (m->eq_type[i] == mjEQ_WELD) std::copy(kWeld.begin(), kWeld.end(), m->eq_data + mjNEQDATA * i);
  }
}

TaskSpec SawyerTaskSpec(std::string id, const std::string& sparse_reward,
                        const SawyerSetting& setting, const mjModel& m) {
  const int hand = mj_name2id(&m, mjOBJ_BODY, "hand");
  std::string reward_variant = fmt::format(
      "goal-{} {}", setting.goal_observable ? "observable" : "hidden",
      setting.dense_reward ? "dense (Meta-World v2 shaped reward, 0 to 10)"
                           : fmt::format("sparse (success - 1, {})", sparse_reward));
  return TaskSpec{.id = std::move(id),
                  .reward_variant = std::move(reward_variant),
                  .obs_dim = kObsDim,
                  .act_dim = kActDim,
                  .action_scale = 1.0,
                  .frame_skip = kFrameSkip,
                  .timestep = m.opt.timestep,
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
                  // sparse: a success step has reward 0; dense: any step paid
                  .rewarded_above = setting.dense_reward ? 0.0 : -1.0,
                  .has_success = true};
}

SawyerTask::SawyerTask(TaskSpec spec, ModelPtr model, const std::string& model_name,
                       const std::array<double, 3>& hand_init, const SawyerSetting& setting,
                       const std::array<double, 3>& goal_low,
                       const std::array<double, 3>& goal_high)
    : MujocoTask(std::move(spec), std::move(model), ActionMapping::kTask),
      setting_(setting),
      goal_low_(goal_low),
      goal_high_(goal_high) {
  const mjModel& m = this->model();
  hand_ = mj_name2id(&m, mjOBJ_BODY, "hand");
  right_claw_ = mj_name2id(&m, mjOBJ_BODY, "rightclaw");
  left_claw_ = mj_name2id(&m, mjOBJ_BODY, "leftclaw");
  mocap_ = m.body_mocapid[mj_name2id(&m, mjOBJ_BODY, "mocap")];
  right_tip_ = mj_name2id(&m, mjOBJ_SITE, "rightEndEffector");
  left_tip_ = mj_name2id(&m, mjOBJ_SITE, "leftEndEffector");
  if (setting.dense_reward && (right_tip_ < 0 || left_tip_ < 0)) {
    core::Fail(core::ErrorKind::kInputData,
               "{} does not fit env.dense_reward: it needs the sites 'rightEndEffector' and "
               "'leftEndEffector' (the fingertips)",
               model_name);
  }
  Settle(model_name, hand_init);
}

StepOutcome SawyerTask::AfterStep(const mjData* d, const PreStep& /*pre*/, const float* action,
                                  float* obs) const noexcept {
  double frame[kFrameDim];
  Frame(d, frame);
  Observe(frame, d->userdata + kUserPrevFrame, d, obs);
  const bool success = Success(frame, d);
  double reward = success ? 0.0 : -1.0;
  if (setting_.dense_reward) {
    double clipped[kFrameDim];
    for (int i = 0; i < kFrameDim; ++i) clipped[i] = ClipFrameValue(i, frame[i]);
    reward = DenseReward(clipped, d, action);
  }
  return {.reward = reward, .terminated = false, .physics_fault = false, .success = success};
}

std::array<double, 3> SawyerTask::TcpCenter(const mjData* d) const noexcept {
  std::array<double, 3> tcp;
  for (int k = 0; k < 3; ++k) {
    tcp[k] = (d->site_xpos[3 * right_tip_ + k] + d->site_xpos[3 * left_tip_ + k]) / 2.0;
  }
  return tcp;
}

std::array<double, 3> SawyerTask::ResetObject(const mjData* d) noexcept {
  return {d->userdata[kUserResetObject], d->userdata[kUserResetObject + 1],
          d->userdata[kUserResetObject + 2]};
}

void SawyerTask::Observe(const double* frame, const double* previous, const mjData* d,
                         float* obs) const noexcept {
  for (int i = 0; i < kFrameDim; ++i) {
    obs[i] = static_cast<float>(ClipFrameValue(i, frame[i]));
    obs[kFrameDim + i] = static_cast<float>(ClipFrameValue(i, previous[i]));
  }
  for (int k = 0; k < 3; ++k) {
    obs[2 * kFrameDim + k] =
        setting_.goal_observable
            ? static_cast<float>(std::clamp(d->userdata[kUserGoal + k], goal_low_[k], goal_high_[k]))
            : 0.0f;
  }
}

void SawyerTask::ApplyTaskAction(mjData* d, const float* action) const noexcept {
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

void SawyerTask::Restore(const StepInputs& s, mjData* d) noexcept {
  d->time = s.time;
  std::copy(s.qpos.begin(), s.qpos.end(), d->qpos);
  std::copy(s.qvel.begin(), s.qvel.end(), d->qvel);
  std::copy(s.act.begin(), s.act.end(), d->act);
  std::copy(s.ctrl.begin(), s.ctrl.end(), d->ctrl);
  std::copy(s.warmstart.begin(), s.warmstart.end(), d->qacc_warmstart);
  std::copy(s.mocap_pos.begin(), s.mocap_pos.end(), d->mocap_pos);
  std::copy(s.mocap_quat.begin(), s.mocap_quat.end(), d->mocap_quat);
}

void SawyerTask::ObserveReset(mjData* d, float* obs) const noexcept {
  double* frame = d->userdata + kUserPrevFrame;
  Frame(d, frame);
  std::copy(frame + kFrameObject, frame + kFrameObject + 3, d->userdata + kUserResetObject);
  Observe(frame, frame, d, obs);
}

// The 250 settling substeps of every reset, from mj_resetData, with the scene where the model
// puts it.
void SawyerTask::Settle(const std::string& model_name, const std::array<double, 3>& hand_init) {
  const mjModel& m = model();
  DataPtr d = MakeData(m);
  mj_resetData(&m, d.get());
  for (int i = 0; i < kSettleIterations; ++i) {
    std::copy(hand_init.begin(), hand_init.end(), d->mocap_pos + 3 * mocap_);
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
  if (right_tip_ >= 0 && left_tip_ >= 0) init_tcp_ = TcpCenter(d.get());
}

void SawyerTask::Frame(const mjData* d, double* f) const noexcept {
  for (int k = 0; k < 3; ++k) f[k] = d->xpos[3 * hand_ + k];
  double sq = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double g = d->xpos[3 * right_claw_ + k] - d->xpos[3 * left_claw_ + k];
    sq += g * g;
  }
  f[3] = std::clamp(std::sqrt(sq) / kGripperSpan, 0.0, 1.0);
  ObjectFrame(d, f + kFrameObject);
  std::fill(f + kFrameObject + 7, f + kFrameDim, 0.0);
}

}  // namespace metaworld
}  // namespace pbac::vecenv
