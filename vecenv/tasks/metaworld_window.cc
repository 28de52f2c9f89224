// Meta-World v2 window-open and window-close in the sparse goal-hidden setting (FuRL's
// window-open-v2-goal-hidden and window-close-v2-goal-hidden). ../shared/spec/metaworld.md
// §2-§6; model vecenv/models/metaworld_sawyer_window.xml (which includes the shared arm,
// metaworld_sawyer_arm.xml). Registry ids: metaworld-window-open (variant "open"),
// metaworld-window-close (variant "close"). The arm's step, observation frame and settling are
// metaworld_sawyer.h's; what is the window's own is below.
//
// Layout (§4.1, §4.3): the window's base position, drawn once per seed from the stream (seed,
// kMetaWorldLayout, 3 for open / 4 for close), so every env, episode and evaluation of a run gets
// the same window: open (x, y, 0.16) with x uniform in [-0.1, 0.1], y in [0.7, 0.9]; close
// (0, y, 0.2) with y uniform in [0.75, 0.9]. As for the drawer (metaworld_drawer.cc), the body
// "window" is a mocap body whose mocap_pos the reset writes, so one read-only mjModel serves
// every layout. The goal is window + (0.2, 0, 0) for open, the window's base for close.
// Reset: the hand's start (0, 0.4, 0.2) is stored as float32 in Meta-World (init_config), so the
// mocap goes to (0, 0.4f, 0.2f) in the 250 settling substeps, which do not touch the window (the
// hand stays 20 cm in front of the handle; the sash's slide is decoupled from the arm), so they
// are run once, when the task is built (tested: the result does not depend on the layout).
// Meta-World places the window and writes the slide's qpos (open 0, close 0.2, open) without a
// forward, so the first observation is the kinematics of the last settling substep's start: the
// hand and gripper one substep (2.5 ms) stale, and for close the handle where a closed sash
// (slide 0) puts it, 0.2 lower in x than the state (§4.2); the first step corrects both. The
// reset reproduces that exactly: it restores the inputs of the last settling substep, places the
// window, runs that substep (mj_step, mj_rnePostConstraint) again, then writes the slide.
// Observation (§3): frame = hand xpos, gripper opening, then the "object": the site
// handleOpenStart (open) or handleCloseStart (close) on the sliding sash, and four zeros; then 7
// zeros. Previous frame and hidden goal as in reach.
// Success (§5.1): |handle_x - goal_x| <= 0.05, the x components only (Meta-World's
// TARGET_RADIUS): open's handle is at window_x - 0.04 + q, so it needs q >= 0.19; close's at
// window_x + 0.01 + q, so q <= 0.04. Reward success - 1, never terminated, 500 steps.
// Per-env state: the arm's (metaworld_sawyer.h), with the window's base in its mocap_pos and in
// userdata[3..5].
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

constexpr int kSlideQpos = metaworld::kObjectQpos;  // window_slide
constexpr int kUserWindow = metaworld::kUserTask;
constexpr double kSuccessDistance = 0.05;  // Meta-World's TARGET_RADIUS, on x alone

// float32 in Meta-World's window tasks: (0, 0.4f, 0.2f) widened to double.
constexpr std::array<double, 3> kHandInit = {0.0, static_cast<double>(0.4f),
                                             static_cast<double>(0.2f)};

enum class Variant { kOpen, kClose };

struct VariantConstants {
  uint64_t layout_stream_index;  // the task's number in kMetaWorldLayout
  std::array<double, 3> layout_low, layout_high;
  double goal_x_offset;  // goal = window base + (this, 0, 0)
  double slide_at_reset;
  const char* handle_site;
};

constexpr VariantConstants kOpen = {
    3, {-0.1, 0.7, 0.16}, {0.1, 0.9, 0.16}, 0.2, 0.0, "handleOpenStart"};
constexpr VariantConstants kClose = {
    4, {0.0, 0.75, 0.2}, {0.0, 0.9, 0.2}, 0.0, 0.2, "handleCloseStart"};

const VariantConstants& ConstantsOf(Variant v) { return v == Variant::kOpen ? kOpen : kClose; }

// The axes whose range is empty take their bound without a draw.
std::array<double, 3> DrawLayout(uint64_t seed, const VariantConstants& c) {
  core::RngStream rng(seed, core::StreamPurpose::kMetaWorldLayout, c.layout_stream_index);
  std::array<double, 3> layout;
  for (int k = 0; k < 3; ++k) {
    layout[k] = c.layout_low[k] == c.layout_high[k] ? c.layout_low[k]
                                                    : rng.Uniform(c.layout_low[k], c.layout_high[k]);
  }
  return layout;
}

class MetaWorldWindow final : public metaworld::SawyerTask {
 public:
  MetaWorldWindow(TaskSpec spec, ModelPtr model, const std::string& model_name, Variant variant,
                  const metaworld::SawyerSetting& setting)
      : SawyerTask(std::move(spec), std::move(model), model_name, kHandInit, setting,
                   metaworld::kHandSpaceLow, metaworld::kHandSpaceHigh),
        variant_(variant),
        constants_(ConstantsOf(variant)) {
    const mjModel& m = this->model();
    handle_site_ = mj_name2id(&m, mjOBJ_SITE, constants_.handle_site);
    window_mocap_ = m.body_mocapid[mj_name2id(&m, mjOBJ_BODY, "window")];
  }

  void Reset(mjData* d, core::RngStream& rng, float* obs) const noexcept override {
    const mjModel& m = model();
    const std::array<double, 3> window = DrawLayout(rng.key().seed, constants_);
    mj_resetData(&m, d);
    Restore(before_last_settling_substep(), d);
    for (int k = 0; k < 3; ++k) {
      d->mocap_pos[3 * window_mocap_ + k] = window[k];
      d->userdata[kUserWindow + k] = window[k];
      d->userdata[kUserGoal + k] = window[k] + (k == 0 ? constants_.goal_x_offset : 0.0);
    }
    mj_step(&m, d);  // the last settling substep, replayed with the window in place
    mj_rnePostConstraint(&m, d);
    d->qpos[kSlideQpos] = constants_.slide_at_reset;  // no forward, as in Meta-World
    ObserveReset(d, obs);
  }

 protected:
  void ObjectFrame(const mjData* d, double* object) const noexcept override {
    for (int k = 0; k < 3; ++k) object[k] = d->site_xpos[3 * handle_site_ + k];
    for (int k = 0; k < 4; ++k) object[3 + k] = 0.0;
  }

  // Meta-World reads the handle from the data's site_xpos, which is the frame's (unclipped)
  // object entry.
  bool Success(const double* frame, const mjData* d) const noexcept override {
    return std::abs(frame[metaworld::kFrameObject] - d->userdata[kUserGoal]) <= kSuccessDistance;
  }

  // window-open's and window-close's compute_reward: obj = the handle (site), handle_init = the
  // first observation's handle, + (0.2, 0, 0) for close (where the open sash really put it);
  // in place = tolerance(|obj_x - goal_x|, [0, 0.05], margin | |init_x - goal_x| - 0.05 |, long
  // tail), where init is the window's base (open) or handle_init (close); reach =
  // tolerance(|obj - tcp|, [0, 0.02], margin | |handle_init - init_tcp| - 0.02 |, long tail for
  // open, gaussian for close); 10 Hamacher(reach, in place).
  double DenseReward(const double* obs_frame, const mjData* d,
                     const float* /*action*/) const noexcept override {
    constexpr double kHandleRadius = 0.02;
    const bool open = variant_ == Variant::kOpen;
    const std::array<double, 3> tcp = TcpCenter(d);
    std::array<double, 3> handle_init = ResetObject(d);
    if (!open) handle_init[0] += constants_.slide_at_reset;
    const double goal_x = d->userdata[kUserGoal];
    const double init_x = open ? d->userdata[kUserWindow] : handle_init[0];
    const double in_place = Tolerance(
        std::abs(obs_frame[metaworld::kFrameObject] - goal_x), 0.0, kSuccessDistance,
        std::abs(std::abs(init_x - goal_x) - kSuccessDistance), Sigmoid::kLongTail);
    double obj_to_tcp = 0.0, init_to_tcp = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double e = d->site_xpos[3 * handle_site_ + k] - tcp[k];
      const double e0 = handle_init[k] - init_tcp()[k];
      obj_to_tcp += e * e;
      init_to_tcp += e0 * e0;
    }
    const double reach = Tolerance(
        std::sqrt(obj_to_tcp), 0.0, kHandleRadius, std::abs(std::sqrt(init_to_tcp) - kHandleRadius),
        open ? Sigmoid::kLongTail : Sigmoid::kGaussian);
    return 10.0 * metaworld::HamacherProduct(reach, in_place);
  }

 private:
  Variant variant_;
  const VariantConstants& constants_;
  int handle_site_ = -1, window_mocap_ = -1;
};

}  // namespace

std::shared_ptr<const Task> MakeMetaWorldWindow(const TaskRequest& request) {
  const metaworld::SawyerSetting setting = metaworld::ResolveSawyerSetting(request);
  PBAC_CHECK(request.variant == "open" || request.variant == "close",
             "metaworld window: unknown variant {}", request.variant);
  const Variant variant = request.variant == "open" ? Variant::kOpen : Variant::kClose;
  ModelPtr model = metaworld::LoadSawyerModel(request);
  const std::string name = TaskModelName(request);
  metaworld::RequireSlideScene(*model, name, "window", "window_slide", {"windowb_a"},
                               {ConstantsOf(variant).handle_site});
  metaworld::ResetMocapWelds(model);
  TaskSpec spec = metaworld::SawyerTaskSpec(std::string(request.id), "|handle_x - goal_x| <= 0.05",
                                            setting, *model);
  return std::make_shared<MetaWorldWindow>(std::move(spec), std::move(model), name, variant,
                                           setting);
}

}  // namespace pbac::vecenv
