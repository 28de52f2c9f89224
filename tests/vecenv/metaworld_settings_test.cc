// Meta-World's other settings on every Meta-World task (env.goal_observable, env.dense_reward;
// vecenv/tasks/metaworld_sawyer.h): the goal in the observation, Meta-World's v2 shaped rewards
// recomputed from the state after its compute_reward (metaworld/envs/mujoco/sawyer_xyz/v2/
// sawyer_*_v2.py and utils/reward_utils.py at fb7ee00e), the Hamacher product against its closed
// form, and the options refused where they do not apply.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "metaworld_test_util.h"
#include "vecenv/tasks/metaworld_sawyer.h"

namespace pbac::vecenv {
namespace {

using testing::BodyId;
using testing::DataOf;
using testing::MakeMujocoTask;
namespace mw = testing::metaworld;
namespace sawyer = vecenv::metaworld;

constexpr std::array<const char*, 5> kIds = {"metaworld-reach", "metaworld-drawer-close",
                                             "metaworld-drawer-open", "metaworld-window-open",
                                             "metaworld-window-close"};

TEST(MetaWorldRewardUtilities, HamacherProduct) {
  EXPECT_NEAR(sawyer::HamacherProduct(0.5, 0.5), 0.25 / 0.75, 1e-15);
  EXPECT_EQ(sawyer::HamacherProduct(1.0, 0.3), 0.3);
  EXPECT_EQ(sawyer::HamacherProduct(0.0, 0.7), 0.0);
  EXPECT_EQ(sawyer::HamacherProduct(0.0, 0.0), 0.0);
}

// The goal shown (clipped to the goal space, which holds every layout's goal) and nothing else
// changed: the same rollout with the goal hidden and shown has the same first 36 values, rewards
// and state.
TEST(MetaWorldSettings, GoalObservableShowsTheGoalAndChangesNothingElse) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    auto hidden = MakeMujocoTask(id);
    auto shown = MakeMujocoTask(id, {.goal_observable = true});
    EXPECT_NE(shown->spec().reward_variant.find("goal-observable"), std::string::npos);
    EXPECT_NE(hidden->spec().reward_variant.find("goal-hidden sparse"), std::string::npos);
    auto a = hidden->MakeInstance();
    auto b = shown->MakeInstance();
    std::vector<float> obs_a(39), obs_b(39);
    core::RngStream rng_a = mw::ResetStream(4), rng_b = mw::ResetStream(4);
    a->Reset(rng_a, obs_a.data());
    b->Reset(rng_b, obs_b.data());
    core::RngStream action_rng(4, core::StreamPurpose::kTest, 7);
    for (int t = 0; t <= 100; ++t) {
      const mjData* d = DataOf(*b);
      ASSERT_EQ(std::memcmp(obs_a.data(), obs_b.data(), sizeof(float) * 36), 0) << t;
      for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(obs_a[36 + k], 0.0f);
        EXPECT_EQ(obs_b[36 + k], static_cast<float>(d->userdata[k])) << t;
      }
      float action[4];
      for (float& x : action) x = static_cast<float>(action_rng.Uniform(-1, 1));
      EXPECT_EQ(a->Step(action, obs_a.data()).reward, b->Step(action, obs_b.data()).reward);
    }
    EXPECT_EQ(std::memcmp(DataOf(*a)->qpos, DataOf(*b)->qpos, sizeof(mjtNum) * 10), 0);
  }
}

// Meta-World's compute_reward recomputed from the state, written from its Python source.
class DenseRewardFromState {
 public:
  DenseRewardFromState(const std::string& id, const mjModel& m, const mjData* settled_reset)
      : id_(id), arm_(mw::ArmIdsOf(m)) {
    if (id.find("drawer") != std::string::npos) link_ = BodyId(m, "drawer_link");
    if (id == "metaworld-window-open") site_ = mj_name2id(&m, mjOBJ_SITE, "handleOpenStart");
    if (id == "metaworld-window-close") site_ = mj_name2id(&m, mjOBJ_SITE, "handleCloseStart");
    // init_tcp: the tcp after the settling substeps, the same every reset; the reset data of the
    // window and drawer-open tasks still holds those (stale) kinematics.
    init_tcp_ = mw::Tcp(arm_, settled_reset);
    handle_init_ = Object(settled_reset);
  }

  double operator()(const mjData* d, const float* action) const {
    const std::array<double, 3> tcp = mw::Tcp(arm_, d), goal = {d->userdata[0], d->userdata[1], d->userdata[2]};
    const auto tol = [](double x, double upper, double margin, bool gaussian) {
      if (x <= upper) return 1.0;
      const double u = (x - upper) / margin;
      return gaussian ? std::pow(0.1, u * u) : 1.0 / (9.0 * u * u + 1.0);
    };
    const auto hamacher = [](double a, double b) {
      return a + b - a * b > 0 ? a * b / (a + b - a * b) : 0.0;
    };
    if (id_ == "metaworld-reach") {
      const std::array<double, 3> hand_init = {0.0, 0.6, 0.2};
      return 10 * tol(Distance(tcp, goal), 0.05, Distance(hand_init, goal), false);
    }
    const std::array<double, 3> obj = Object(d);
    if (id_ == "metaworld-drawer-close") {
      const std::array<double, 3> obj_init = handle_init_;
      const double to_goal = Distance(obj, goal);
      const double in_place = tol(to_goal, 0.05, std::abs(Distance(obj_init, goal) - 0.05), false);
      double reach = tol(Distance(obj, tcp), 0.005, std::abs(Distance(obj_init, init_tcp_) - 0.005), true);
      reach = hamacher(reach, std::min(std::max(0.0, static_cast<double>(action[3])), 1.0));
      return 10 * (to_goal <= 0.065 ? 1.0 : hamacher(reach, in_place));
    }
    if (id_ == "metaworld-drawer-open") {
      std::array<double, 3> hand, handle_init, e, e0;
      for (int k = 0; k < 3; ++k) {
        const double lo[3] = {-0.525, 0.348, -0.0525}, hi[3] = {0.525, 1.025, 0.7};
        hand[k] = std::clamp(d->xpos[3 * arm_.hand + k], lo[k], hi[k]);
        handle_init[k] = goal[k] + (k == 1 ? 0.2 : 0.0);
        const double s = k < 2 ? 3.0 : 1.0;
        e[k] = (obj[k] - hand[k]) * s;
        e0[k] = (handle_init[k] - init_tcp_[k]) * s;
      }
      const std::array<double, 3> zero = {0, 0, 0};
      return 5 * (tol(Distance(e, zero), 0.01, Distance(e0, zero), false) +
                  tol(Distance(obj, goal), 0.02, 0.2, false));
    }
    const bool open = id_ == "metaworld-window-open";
    std::array<double, 3> handle_init = handle_init_;
    if (!open) handle_init[0] += 0.2;
    const double init_x = open ? d->userdata[3] : handle_init[0];
    const double in_place = tol(std::abs(obj[0] - goal[0]), 0.05, std::abs(std::abs(init_x - goal[0]) - 0.05), false);
    const double reach = tol(Distance(obj, tcp), 0.02, std::abs(Distance(handle_init, init_tcp_) - 0.02), !open);
    return 10 * hamacher(reach, in_place);
  }

 private:
  static double Distance(const std::array<double, 3>& a, const std::array<double, 3>& b) {
    return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                     (a[2] - b[2]) * (a[2] - b[2]));
  }
  std::array<double, 3> Object(const mjData* d) const {
    std::array<double, 3> o{};
    for (int k = 0; k < 3; ++k) {
      if (link_ >= 0) {
        const double offset[3] = {0.0, -0.16, id_ == "metaworld-drawer-close" ? 0.05 : 0.0};
        o[k] = d->xpos[3 * link_ + k] + offset[k];
      } else if (site_ >= 0) {
        o[k] = d->site_xpos[3 * site_ + k];
      }
    }
    return o;
  }

  std::string id_;
  mw::ArmIds arm_;
  int link_ = -1, site_ = -1;
  std::array<double, 3> init_tcp_{}, handle_init_{};
};

// Every step of a rollout that moves the hand toward the task's object and then randomly: the
// dense reward equals Meta-World's recomputed from the state, lies in [0, 10], and the sparse
// task's reward (success - 1) on the same actions is unchanged by the setting.
TEST(MetaWorldSettings, DenseRewardIsMetaWorldsFromTheState) {
  for (const char* id : kIds) {
    SCOPED_TRACE(id);
    auto dense = MakeMujocoTask(id, {.dense_reward = true});
    auto sparse = MakeMujocoTask(id);
    EXPECT_NE(dense->spec().reward_variant.find("dense"), std::string::npos);
    EXPECT_EQ(dense->spec().rewarded_above, 0.0);
    const mjModel& m = dense->model();
    auto a = dense->MakeInstance();
    auto b = sparse->MakeInstance();
    std::vector<float> obs_a(39), obs_b(39);
    core::RngStream rng_a = mw::ResetStream(6), rng_b = mw::ResetStream(6);
    a->Reset(rng_a, obs_a.data());
    b->Reset(rng_b, obs_b.data());
    const mjData* d = DataOf(*a);
    // The reset data: mw::Tcp of a window or drawer-open reset is the settled init_tcp; for
    // reach and drawer-close, whose resets run a forward, it is taken from a drawer-open reset
    // of the same settling instead (reach ignores it; drawer-close checks it below).
    const DenseRewardFromState expected(id, m, d);
    const bool forward_at_reset =
        std::string(id) == "metaworld-reach" || std::string(id) == "metaworld-drawer-close";
    core::RngStream action_rng(6, core::StreamPurpose::kTest, 8);
    double max_reward = 0.0;
    for (int t = 0; t < 250; ++t) {
      float action[4];
      for (float& x : action) x = static_cast<float>(action_rng.Uniform(-1, 1));
      if (t < 30) action[1] = 1.0f, action[2] = -0.3f;  // toward the object
      const double r = a->Step(action, obs_a.data()).reward;
      b->Step(action, obs_b.data());
      ASSERT_GE(r, 0.0);
      ASSERT_LE(r, 10.0);
      max_reward = std::max(max_reward, r);
      if (!forward_at_reset) {
        EXPECT_NEAR(r, expected(d, action), 1e-12) << t;
      }
      EXPECT_EQ(std::memcmp(obs_a.data(), obs_b.data(), sizeof(float) * 39), 0) << t;
    }
    EXPECT_GT(max_reward, 0.0);
  }
}

// drawer-close and reach recomputed with init_tcp taken from the settled state (their resets
// run a forward after it, so the reset data does not hold it): the settling's final tcp is the
// same in every task built on this arm at the same hand start, drawer-open's included.
TEST(MetaWorldSettings, DenseRewardOfTheTasksWithAForwardAtReset) {
  for (const char* id : {"metaworld-drawer-close", "metaworld-reach"}) {
    SCOPED_TRACE(id);
    auto dense = MakeMujocoTask(id, {.dense_reward = true});
    auto open = MakeMujocoTask("metaworld-drawer-open");
    auto env_open = open->MakeInstance();
    std::vector<float> obs(39);
    core::RngStream rng_open = mw::ResetStream(6);
    env_open->Reset(rng_open, obs.data());
    auto env = dense->MakeInstance();
    core::RngStream rng = mw::ResetStream(6);
    env->Reset(rng, obs.data());
    const mjData* d = DataOf(*env);
    // The handle at reset from this task's own reset, init_tcp from drawer-open's (same hand
    // start (0, 0.6f, 0.2f) for drawer-close; reach's float64 start does not enter its reward).
    mjData* open_reset = DataOf(*env_open);
    DataPtr mixed = MakeData(dense->model());
    mj_copyData(mixed.get(), &dense->model(), d);
    const mw::ArmIds arm = mw::ArmIdsOf(dense->model());
    for (int s : {arm.right_tip, arm.left_tip}) {
      std::copy_n(open_reset->site_xpos + 3 * s, 3, mixed->site_xpos + 3 * s);
    }
    const DenseRewardFromState expected(id, dense->model(), mixed.get());
    core::RngStream action_rng(6, core::StreamPurpose::kTest, 9);
    for (int t = 0; t < 200; ++t) {
      float action[4];
      for (float& x : action) x = static_cast<float>(action_rng.Uniform(-1, 1));
      if (t < 30) action[1] = 1.0f, action[2] = -0.3f;
      const double r = env->Step(action, obs.data()).reward;
      EXPECT_NEAR(r, expected(d, action), 1e-12) << t;
    }
  }
}

TEST(MetaWorldSettings, RefusedOnOtherTasks) {
  for (const std::string& id : TaskIds()) {
    if (id.starts_with("metaworld-")) continue;
    SCOPED_TRACE(id);
    for (const TaskOptions& o : {TaskOptions{.goal_observable = true}, TaskOptions{.dense_reward = true}}) {
      try {
        MakeTask(id, o);
        ADD_FAILURE() << "accepted";
      } catch (const core::Error& e) {
        EXPECT_EQ(e.kind(), core::ErrorKind::kUsage);
        EXPECT_NE(std::string(e.what()).find("is not a Meta-World task"), std::string::npos) << e.what();
      }
    }
  }
  for (const char* id : kIds) mw::ExpectNoTaskOptions(id);
}

}  // namespace
}  // namespace pbac::vecenv
