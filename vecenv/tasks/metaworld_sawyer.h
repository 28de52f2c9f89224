// The Sawyer arm shared by every Meta-World v2 task in the sparse goal-hidden setting (FuRL's
// *-v2-goal-hidden): its step, observation frame, settling and model checks.
// ../shared/spec/metaworld.md §2-§5; the arm's model is vecenv/models/metaworld_sawyer_arm.xml,
// which each task's model includes. A task derives from SawyerTask and writes only its own part:
// its scene (model file and checks), reset layout, object observation and success
// (vecenv/tasks/metaworld_reach.cc, metaworld_drawer.cc, metaworld_window.cc).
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
// opening clip(|xpos(rightclaw) - xpos(leftclaw)| / 0.1, 0, 1), the task's object (7: position
// and quaternion, ObjectFrame), 7 zeros (a second object's slot). The previous frame is the
// frame of the state the step started from (at a reset: the reset's own frame). Goal hidden: the
// goal part is 0. Both frames are clipped to the observation space (hand to
// [(-0.525, 0.348, -0.0525), (0.525, 1.025, 0.7)], gripper to [-1, 1], the object unbounded); a
// reset's observation is not clipped in Meta-World, but its values lie inside those bounds (the
// hand starts at about (0, 0.6, 0.19)), so the clip changes nothing.
// Reward (§5): success - 1 (the task's Success), also reported as StepOutcome::success
// (has_success); never terminated; 500 steps (VecEnv truncates).
// Meta-World's other settings (SawyerSetting, from TaskOptions):
// - goal_observable (env.goal_observable; FuRL's and Meta-World's *-goal-observable): the
//   observation's last 3 values are the goal, clipped to the task's goal space. The layout is
//   still drawn once per seed: Meta-World's goal-observable constructor freezes it the same way
//   (env_dict._create_observable_goal_envs sets _freeze_rand_vec after the first reset).
// - dense_reward (env.dense_reward): Meta-World's v2 compute_reward (in [0, 10]) in place of
//   success - 1, the task's DenseReward; success (StepOutcome) is unchanged.
// Settling (§4.2): every reset runs mj_resetData, then 50 times (mocap to the task's hand start,
// orientation (1, 0, 1, 0), ctrl (-1, 1): open, 5 substeps, mj_rnePostConstraint): the same 250
// substeps from the same state at every reset. They are run once when the task is built; a reset
// restores the inputs of the next mj_step they leave (settled()), which gives the same bytes as
// running them (tested), or those of their last substep (before_last_settling_substep()).
// Per-env state, all in mjData fields a checkpoint keeps: mocap_pos (the hand target, moved every
// step), userdata[0..2] the goal, userdata[3..5] the task's own, userdata[6..23] the frame of
// the state the current step started from (written by ApplyTaskAction before the physics, shown
// as the observation's previous frame), userdata[24..26] the object position the episode's
// first observation showed (Meta-World's obj_init_pos / handle_pos_init, which its dense
// rewards read).
#pragma once

#include <array>
#include <cstddef>
#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"

namespace pbac::vecenv::metaworld {

constexpr int kObsDim = 39, kActDim = 4, kFrameDim = 18;
constexpr int kFrameSkip = 5;
constexpr int kMaxEpisodeSteps = 500;
constexpr int kFrameObject = 4;  // a frame's object entries: [4, 11)
constexpr int kObjectQpos = 9;   // the task object's first qpos, after the arm's 9
// Meta-World's hand_low / hand_high: the mocap's clipping box, and the goal space of the drawer
// and window tasks.
constexpr std::array<double, 3> kHandSpaceLow = {-0.5, 0.40, 0.05}, kHandSpaceHigh = {0.5, 1.0, 0.5};

// userdata layout (see the file comment).
constexpr int kUserGoal = 0, kUserTask = 3, kUserPrevFrame = 6;
constexpr int kUserResetObject = kUserPrevFrame + kFrameDim;  // 24
constexpr int kUserSize = kUserResetObject + 3;               // 27

struct SawyerSetting {
  bool goal_observable = false;
  bool dense_reward = false;
};

// The request's setting; throws core::Error(kUsage) for an option no Sawyer task has.
SawyerSetting ResolveSawyerSetting(const TaskRequest& request);

// Meta-World's reward utilities (metaworld/envs/mujoco/utils/reward_utils.py): its tolerance()
// is dm_control's, vecenv::Tolerance (vecenv/reward_terms.h) with value_at_margin 0.1; and
// hamacher_product: a b / (a + b - a b), 0 where the denominator is 0 (a, b in [0, 1]).
double HamacherProduct(double a, double b);

// The inputs of one mj_step (those a reset restores).
struct StepInputs {
  double time = 0.0;
  std::vector<double> qpos, qvel, act, ctrl, warmstart, mocap_pos, mocap_quat;
};

// The task's model, the built-in one (which includes the arm, metaworld_sawyer_arm.xml) or the
// request's model_file; see LoadTaskModel.
ModelPtr LoadSawyerModel(const TaskRequest& request);

// True when body "mocap" is a mocap body welded to body "hand" (both must exist).
bool MocapWeldedToHand(const mjModel& m);

// The model checks of a scene whose object is the mocap body `object_body` with the slide
// `slide_joint` at qpos[kObjectQpos] (the drawer and window tasks): dims (10, 10, 2), the arm's bodies,
// `other_bodies` and `sites`, the mocap welded to the hand, nuserdata >= kUserSize. Throws
// core::Error(kInputData) naming `name` and what does not fit.
void RequireSlideScene(const mjModel& m, const std::string& name, const char* object_body,
                       const char* slide_joint, std::initializer_list<const char*> other_bodies,
                       std::initializer_list<const char*> sites);

// Meta-World's reset_mocap_welds: every weld's eq_data row becomes anchor 0, relative position
// 0, relative orientation identity, torquescale 1 (MuJoCo 2.2.2's 11-value layout). Without it
// the compiler's relative pose (the hand's pose at qpos0) would keep the hand offset from the
// mocap. For a model just compiled, that nothing else holds yet: its last edit before the task
// shares it read-only.
void ResetMocapWelds(const ModelPtr& model);

// The spec every Sawyer task has (39 observations, 4 actions, 5 substeps, 500 steps, PostStep
// kRnePostConstraintForward, coverage of the hand's xy over the mocap box, has_success); the
// reward variant names `sparse_reward` (the success condition) or the dense reward.
TaskSpec SawyerTaskSpec(std::string id, const std::string& sparse_reward,
                        const SawyerSetting& setting, const mjModel& m);

class SawyerTask : public MujocoTask {
 public:
  // The step's observation (frame of d, previous frame from userdata), success - 1 and success.
  StepOutcome AfterStep(const mjData* d, const PreStep& pre, const float* action,
                        float* obs) const noexcept final;

 protected:
  // Runs the settling substeps with the mocap at hand_init; throws core::Error(kInputData) if
  // they fault (only a user's model can). `model_name` names the model in that message.
  // [goal_low, goal_high] is the task's goal space (the observation's bounds on the goal).
  SawyerTask(TaskSpec spec, ModelPtr model, const std::string& model_name,
             const std::array<double, 3>& hand_init, const SawyerSetting& setting,
             const std::array<double, 3>& goal_low, const std::array<double, 3>& goal_high);

  void ApplyTaskAction(mjData* d, const float* action) const noexcept final;

  // The task's object entries of a frame (7 values: position, quaternion) from d's kinematics.
  virtual void ObjectFrame(const mjData* d, double* object) const noexcept = 0;
  // Success in the state d, whose unclipped frame is `frame`.
  virtual bool Success(const double* frame, const mjData* d) const noexcept = 0;
  // Meta-World's v2 compute_reward in the state d after `action`: `obs_frame` is the clipped
  // frame (Meta-World's float64 observation, which some rewards read), the tcp and the reset's
  // values as below.
  virtual double DenseReward(const double* obs_frame, const mjData* d,
                             const float* action) const noexcept = 0;

  // The fingertip midpoint in d's kinematics (Meta-World's tcp_center).
  std::array<double, 3> TcpCenter(const mjData* d) const noexcept;
  // tcp_center at the end of the settling substeps (Meta-World's init_tcp; the same every reset).
  const std::array<double, 3>& init_tcp() const { return init_tcp_; }
  // The object position of the episode's first observation (userdata[24..26]).
  static std::array<double, 3> ResetObject(const mjData* d) noexcept;

  // The inputs of the mj_step after the settling substeps, and of their last substep.
  const StepInputs& settled() const { return settled_; }
  const StepInputs& before_last_settling_substep() const { return before_last_substep_; }
  // Writes `s` into d (after mj_resetData).
  static void Restore(const StepInputs& s, mjData* d) noexcept;
  // The end of a reset: d's frame becomes the previous frame, and the observation shows it as
  // both frames; its object position is kept as ResetObject.
  void ObserveReset(mjData* d, float* obs) const noexcept;

 private:
  void Settle(const std::string& model_name, const std::array<double, 3>& hand_init);
  // One frame of the observation, unclipped, from d's current kinematics.
  void Frame(const mjData* d, double* f) const noexcept;
  // The observation from a frame, the previous frame and the goal in d.
  void Observe(const double* frame, const double* previous, const mjData* d,
               float* obs) const noexcept;

  SawyerSetting setting_;
  std::array<double, 3> goal_low_, goal_high_, init_tcp_{};
  int hand_ = -1, right_claw_ = -1, left_claw_ = -1, mocap_ = -1, right_tip_ = -1, left_tip_ = -1;
  StepInputs settled_, before_last_substep_;
};

}  // namespace pbac::vecenv::metaworld
