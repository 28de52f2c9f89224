// VecEnv: determinism over thread counts, equality with one-env-at-a-time stepping, autoreset,
// bad actions, clipping, physics faults, and checkpoint state. The EveryTask suite runs on every
// registered task (Registry/EveryTask.<check>/<id>): its spec and first observation, determinism
// across thread counts, checkpoint round trips, a physics fault and the optional success buffer.
#include <unistd.h>

#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/checkpoint_file.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "test_util.h"
#include "vecenv/vec_env.h"

namespace pbac::vecenv {
namespace {

using testing::DataOf;

// Everything a run produced, step after step, for byte comparisons.
struct Trace {
  std::vector<float> obs, final_obs, reward;
  std::vector<uint8_t> flags;
  bool operator==(const Trace&) const = default;
};

void Append(Trace& trace, const StepBuffers& b) {
  trace.obs.insert(trace.obs.end(), b.obs.begin(), b.obs.end());
  trace.final_obs.insert(trace.final_obs.end(), b.final_obs.begin(), b.final_obs.end());
  trace.reward.insert(trace.reward.end(), b.reward.begin(), b.reward.end());
  for (int i = 0; i < b.num_envs; ++i) {
    trace.flags.push_back(static_cast<uint8_t>(b.terminated[i] | (b.truncated[i] << 1) |
                                               (b.physics_reset[i] << 2)));
  }
}

// Random actions from one stream per (step batch), slightly beyond [-1, 1] to exercise clipping.
void FillActions(core::RngStream& rng, std::vector<float>& actions) {
  for (float& a : actions) a = static_cast<float>(rng.Uniform(-1.2, 1.2));
}

Trace RunVecEnv(const std::string& id, int num_envs, int threads, int steps, uint64_t seed = 42,
                int chunk_size = 0) {
  auto task = MakeTask(id);
  VecEnv envs(task, {.num_envs = num_envs, .seed = seed, .chunk_size = chunk_size});
  core::ThreadPool pool(threads);
  StepBuffers buf(envs);
  std::vector<float> actions(static_cast<size_t>(num_envs) * envs.spec().act_dim);
  core::RngStream action_rng(seed, core::StreamPurpose::kTest, 99);
  Trace trace;
  envs.Reset(pool, buf.obs_view());
  for (int t = 0; t < steps; ++t) {
    FillActions(action_rng, actions);
    envs.Step(pool, {actions.data(), num_envs, envs.spec().act_dim}, buf.view());
    Append(trace, buf);
  }
  return trace;
}

bool BytesEqual(const Trace& a, const Trace& b) {
  auto same = [](const auto& x, const auto& y) {
    return x.size() == y.size() &&
           std::memcmp(x.data(), y.data(), x.size() * sizeof(x[0])) == 0;
  };
  return same(a.obs, b.obs) && same(a.final_obs, b.final_obs) && same(a.reward, b.reward) &&
         same(a.flags, b.flags);
}

TEST(VecEnv, ByteIdenticalForOneTwoAndFourThreads) {
  const Trace one = RunVecEnv("hopper", 16, 1, 1000);
  const Trace two = RunVecEnv("hopper", 16, 2, 1000);
  const Trace four = RunVecEnv("hopper", 16, 4, 1000, 42, /*chunk_size=*/3);
  EXPECT_TRUE(BytesEqual(one, two));
  EXPECT_TRUE(BytesEqual(one, four));
  // Many episodes ended on the way, so autoreset paths are inside the comparison.
  int ended = 0;
  for (uint8_t f : one.flags) ended += (f & 3) != 0;
  EXPECT_GT(ended, 100);
  EXPECT_FALSE(BytesEqual(one, RunVecEnv("hopper", 16, 2, 1000, /*seed=*/43)));
}

// The suite every registered task runs (EveryTask/<id>), generated from the registry: a new task
// gets it without an edit here; its own test keeps only what is specific to it.
class EveryTask : public ::testing::TestWithParam<std::string> {};

std::string TestName(const ::testing::TestParamInfo<std::string>& info) {
  std::string name = info.param;
  for (char& c : name) {
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  }
  return name;
}

INSTANTIATE_TEST_SUITE_P(Registry, EveryTask, ::testing::ValuesIn(TaskIds()), TestName);

// Through its episode boundaries where it has short ones, and across a time limit.
TEST_P(EveryTask, ByteIdenticalAcrossThreads) {
  const std::string& id = GetParam();
  const int steps = MakeTask(id)->spec().max_episode_steps + 50;
  EXPECT_TRUE(BytesEqual(RunVecEnv(id, 6, 1, steps), RunVecEnv(id, 6, 2, steps, 42, 1)));
}

// The state and the derived fields a task or the next step may read, bit for bit: a rebuilt env
// must equal the original in all of them, and so must two ways of stepping that claim to be the
// same, not only in what the next observations show.
bool DerivedFieldsEqual(const mjModel& m, const mjData& a, const mjData& b) {
  const auto same = [](const mjtNum* x, const mjtNum* y, int n) {
    return std::memcmp(x, y, sizeof(mjtNum) * n) == 0;
  };
  return a.time == b.time && a.ncon == b.ncon && a.nefc == b.nefc && same(a.qpos, b.qpos, m.nq) &&
         same(a.qvel, b.qvel, m.nv) && same(a.ctrl, b.ctrl, m.nu) &&
         same(a.qacc_warmstart, b.qacc_warmstart, m.nv) &&
         same(a.userdata, b.userdata, m.nuserdata) &&
         same(a.mocap_pos, b.mocap_pos, 3 * m.nmocap) &&
         same(a.mocap_quat, b.mocap_quat, 4 * m.nmocap) && same(a.xpos, b.xpos, 3 * m.nbody) &&
         same(a.xmat, b.xmat, 9 * m.nbody) && same(a.xipos, b.xipos, 3 * m.nbody) &&
         same(a.geom_xpos, b.geom_xpos, 3 * m.ngeom) &&
         same(a.site_xpos, b.site_xpos, 3 * m.nsite) &&
         same(a.subtree_com, b.subtree_com, 3 * m.nbody) && same(a.cvel, b.cvel, 6 * m.nbody) &&
         same(a.cinert, b.cinert, 10 * m.nbody) && same(a.qfrc_bias, b.qfrc_bias, m.nv) &&
         same(a.qfrc_passive, b.qfrc_passive, m.nv) &&
         same(a.actuator_length, b.actuator_length, m.nu) &&
         same(a.actuator_velocity, b.actuator_velocity, m.nu) &&
         same(a.cfrc_ext, b.cfrc_ext, 6 * m.nbody);
}

enum class SavePoint { kAfterReset, kMidRun, kAfterTimeLimit };

// One checkpoint round trip of task `id` saved at `save_point` (see the test below).
void ExpectCheckpointRoundTrip(const std::string& id, SavePoint save_point,
                               const std::filesystem::path& path,
                               int* saved_right_after_an_episode_end) {
  constexpr int kEnvs = 4;
  auto task = MakeTask(id);
  const int act_dim = task->spec().act_dim;
  VecEnv a(task, {.num_envs = kEnvs, .seed = 42});
  core::ThreadPool one(1), two(2);
  StepBuffers buf_a(a);
  std::vector<float> actions(static_cast<size_t>(kEnvs) * act_dim);
  core::RngStream action_rng(42, core::StreamPurpose::kTest, 99);
  a.Reset(one, buf_a.obs_view());
  if (save_point == SavePoint::kMidRun) {
    bool episode_ended = false;
    for (int t = 0; t < 300 && !(t >= 25 && episode_ended); ++t) {
      FillActions(action_rng, actions);
      a.Step(one, {actions.data(), kEnvs, act_dim}, buf_a.view());
      episode_ended = false;
      for (int i = 0; i < kEnvs; ++i) episode_ended |= buf_a.terminated[i] || buf_a.truncated[i];
    }
    *saved_right_after_an_episode_end += episode_ended;
  } else if (save_point == SavePoint::kAfterTimeLimit) {
    for (int t = 0; t < task->spec().max_episode_steps; ++t) {
      FillActions(action_rng, actions);
      a.Step(one, {actions.data(), kEnvs, act_dim}, buf_a.view());
    }
  }
  core::CheckpointWriter w;
  a.SaveState(w, "envs");
  w.Commit(path);
  VecEnv b(task, {.num_envs = kEnvs, .seed = 42});
  StepBuffers buf_b(b);
  b.Reset(two, buf_b.obs_view());
  EXPECT_EQ(b.LoadState(core::CheckpointReader::Open(path), "envs"), 0);
  if (const auto* mujoco = dynamic_cast<const MujocoTask*>(task.get())) {
    for (int i = 0; i < kEnvs; ++i) {
      EXPECT_TRUE(DerivedFieldsEqual(mujoco->model(), *DataOf(a.env(i)), *DataOf(b.env(i))))
          << "env " << i;
    }
  }
  Trace trace_a, trace_b;
  for (int t = 0; t < 60; ++t) {
    FillActions(action_rng, actions);
    a.Step(one, {actions.data(), kEnvs, act_dim}, buf_a.view());
    b.Step(two, {actions.data(), kEnvs, act_dim}, buf_b.view());
    Append(trace_a, buf_a);
    Append(trace_b, buf_b);
  }
  EXPECT_TRUE(BytesEqual(trace_a, trace_b));
  for (int i = 0; i < kEnvs; ++i) {
    EXPECT_EQ(a.episode_step(i), b.episode_step(i));
    EXPECT_EQ(a.counters(i).steps, b.counters(i).steps);
    EXPECT_EQ(a.counters(i).episodes, b.counters(i).episodes);
    EXPECT_EQ(a.counters(i).clipped_action_values, b.counters(i).clipped_action_values);
  }
}

// Checkpoints: the task saved right after its reset (where a task's reset leaves stale
// kinematics, as Meta-World's do, they must come back too), mid-run (right after a step in which
// an episode ended, where the task has short episodes, so that both rebuild paths run) and right
// after the time-limit autoreset, each loaded into a fresh VecEnv on another thread count, holds
// the same state and derived fields and continues byte-identically.
TEST_P(EveryTask, ContinuesByteIdenticallyAfterCheckpointLoad) {
  const std::string& id = GetParam();
  const auto path = std::filesystem::temp_directory_path() /
                    ("pbac_vecenv_ckpt_" + std::to_string(::getpid()) + "_" + TestName({id, 0}) +
                     ".pbac");
  int saved_right_after_an_episode_end = 0;
  for (const SavePoint save_point :
       {SavePoint::kAfterReset, SavePoint::kMidRun, SavePoint::kAfterTimeLimit}) {
    SCOPED_TRACE(static_cast<int>(save_point));
    ExpectCheckpointRoundTrip(id, save_point, path, &saved_right_after_an_episode_end);
  }
  // Tasks that end episodes early (hopper, walker2d, ant, humanoid and their variants) must have
  // been saved right after such a step.
  static const std::set<std::string> kTerminating = {
      "hopper", "hopper-sparse", "hopper-verysparse", "walker2d", "walker2d-sparse", "ant",
      "ant-sparse", "ant-verysparse", "humanoid", "humanoid-sparse", "humanoid-verysparse"};
  if (kTerminating.contains(id)) {
    EXPECT_EQ(saved_right_after_an_episode_end, 1);
  }
  std::filesystem::remove(path);
}

TEST(VecEnvCheckpoint, AnotherEnvCountIsRefusedNamingBothShapes) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("pbac_vecenv_ckpt_count_" + std::to_string(::getpid()) + ".pbac");
  int unused = 0;
  ExpectCheckpointRoundTrip("pendulum", SavePoint::kAfterReset, path, &unused);
  VecEnv other(MakeTask("pendulum"), {.num_envs = 3, .seed = 42});
  try {
    other.LoadState(core::CheckpointReader::Open(path), "envs");
    ADD_FAILURE() << "no throw";
  } catch (const core::Error& e) {
    EXPECT_EQ(e.kind(), core::ErrorKind::kInputData);
    EXPECT_NE(std::string(e.what()).find("this run has 3 x (obs 3, act 1"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove(path);
}

// A non-finite velocity in one env of a MuJoCo task ends only that env's episode, as a physics
// reset (truncated, reward 0, final_obs the last valid observation), and the other envs step as
// a fault-free twin does; the fault is counted once, and the next step is normal.
TEST_P(EveryTask, PhysicsFaultEndsOnlyThatEnvsEpisode) {
  auto task = MakeTask(GetParam());
  if (dynamic_cast<const MujocoTask*>(task.get()) == nullptr) GTEST_SKIP() << "no MuJoCo model";
  constexpr int kEnvs = 3, kFaulty = 1;
  const int obs_dim = task->spec().obs_dim, act_dim = task->spec().act_dim;
  core::ThreadPool pool(2);
  VecEnv clean(task, {.num_envs = kEnvs, .seed = 5});
  VecEnv faulty(task, {.num_envs = kEnvs, .seed = 5});
  StepBuffers clean_buf(clean), faulty_buf(faulty);
  clean.Reset(pool, clean_buf.obs_view());
  faulty.Reset(pool, faulty_buf.obs_view());
  std::vector<float> actions(static_cast<size_t>(kEnvs) * act_dim, 0.1f);
  const auto step_both = [&] {
    clean.Step(pool, {actions.data(), kEnvs, act_dim}, clean_buf.view());
    faulty.Step(pool, {actions.data(), kEnvs, act_dim}, faulty_buf.view());
  };
  for (int t = 0; t < 5; ++t) step_both();
  ASSERT_EQ(clean_buf.obs, faulty_buf.obs);
  const std::vector<float> obs_before = faulty_buf.obs;
  DataOf(faulty.env(kFaulty))->qvel[0] = std::numeric_limits<double>::quiet_NaN();
  step_both();
  for (int i = 0; i < kEnvs; ++i) {
    if (i == kFaulty) continue;
    EXPECT_EQ(faulty_buf.physics_reset[i], 0) << i;
    EXPECT_EQ(faulty_buf.reward[i], clean_buf.reward[i]) << i;
    EXPECT_EQ(0, std::memcmp(&faulty_buf.obs[size_t(i) * obs_dim], &clean_buf.obs[size_t(i) * obs_dim],
                             sizeof(float) * obs_dim)) << i;
  }
  EXPECT_EQ(faulty_buf.physics_reset[kFaulty], 1);
  EXPECT_EQ(faulty_buf.truncated[kFaulty], 1);
  EXPECT_EQ(faulty_buf.terminated[kFaulty], 0);
  EXPECT_EQ(faulty_buf.reward[kFaulty], 0.0f);
  EXPECT_EQ(0, std::memcmp(&faulty_buf.final_obs[size_t(kFaulty) * obs_dim],
                           &obs_before[size_t(kFaulty) * obs_dim], sizeof(float) * obs_dim));
  for (float x : faulty_buf.obs) EXPECT_TRUE(std::isfinite(x));
  EXPECT_EQ(faulty.episode_step(kFaulty), 0);
  // Its physics restarted from the reset state: at a fresh reset's time (0 for Gymnasium's).
  auto fresh = task->MakeInstance();
  core::RngStream fresh_rng(1, core::StreamPurpose::kTest, 0);
  std::vector<float> fresh_obs(obs_dim);
  fresh->Reset(fresh_rng, fresh_obs.data());
  EXPECT_EQ(DataOf(faulty.env(kFaulty))->time, DataOf(*fresh)->time);
  EXPECT_EQ(faulty.counters(kFaulty).physics_resets, 1);
  EXPECT_EQ(faulty.TotalCounters().physics_resets, 1);
  step_both();
  EXPECT_EQ(faulty_buf.physics_reset[kFaulty], 0);
  EXPECT_EQ(faulty.TotalCounters().physics_resets, 1);
  // MuJoCo's warning went to our handler, not to a log file in the working directory.
  EXPECT_FALSE(std::filesystem::exists("MUJOCO_LOG.TXT"));
}

// The same envs stepped one at a time, by hand, with the documented semantics.
TEST(VecEnv, EqualsOneEnvAtATimeStepping) {
  constexpr int kEnvs = 6, kSteps = 700;
  const uint64_t seed = 42;
  auto task = MakeTask("hopper");
  const int obs_dim = 11, act_dim = 3;

  std::vector<std::unique_ptr<EnvInstance>> singles;
  std::vector<core::RngStream> rngs;
  std::vector<int> steps_in_episode(kEnvs, 0);
  Trace expected;
  std::vector<float> obs(kEnvs * obs_dim), final_obs(kEnvs * obs_dim), reward(kEnvs);
  for (int i = 0; i < kEnvs; ++i) {
    singles.push_back(task->MakeInstance());
    rngs.emplace_back(seed, core::StreamPurpose::kEnvReset, i);
    singles[i]->Reset(rngs[i], &obs[i * obs_dim]);
  }
  core::RngStream action_rng(seed, core::StreamPurpose::kTest, 99);
  std::vector<float> actions(kEnvs * act_dim);
  for (int t = 0; t < kSteps; ++t) {
    FillActions(action_rng, actions);
    for (int i = 0; i < kEnvs; ++i) {
      float a[3];
      for (int j = 0; j < act_dim; ++j) a[j] = std::clamp(actions[i * act_dim + j], -1.0f, 1.0f);
      const StepOutcome out = singles[i]->Step(a, &final_obs[i * obs_dim]);
      ASSERT_FALSE(out.physics_fault);
      reward[i] = static_cast<float>(out.reward);
      const bool truncated = ++steps_in_episode[i] >= 1000;
      expected.flags.push_back(static_cast<uint8_t>(out.terminated | (truncated << 1)));
      if (out.terminated || truncated) {
        singles[i]->Reset(rngs[i], &obs[i * obs_dim]);
        steps_in_episode[i] = 0;
      } else {
        std::memcpy(&obs[i * obs_dim], &final_obs[i * obs_dim], sizeof(float) * obs_dim);
      }
    }
    expected.obs.insert(expected.obs.end(), obs.begin(), obs.end());
    expected.final_obs.insert(expected.final_obs.end(), final_obs.begin(), final_obs.end());
    expected.reward.insert(expected.reward.end(), reward.begin(), reward.end());
  }
  EXPECT_TRUE(BytesEqual(expected, RunVecEnv("hopper", kEnvs, 2, kSteps, seed)));
}

TEST(VecEnv, AutoresetReturnsFinalObsAndStartsTheNextEpisode) {
  auto task = testing::MakeMujocoTask("hopper");
  VecEnv envs(task, {.num_envs = 4, .seed = 3});
  core::ThreadPool pool(2);
  StepBuffers buf(envs);
  envs.Reset(pool, buf.obs_view());
  // Full thigh torque on every env: the hopper falls within a few hundred steps.
  std::vector<float> actions(4 * 3, 0.0f);
  for (int i = 0; i < 4; ++i) actions[i * 3] = 1.0f;
  bool saw_end = false, saw_continue = false;
  for (int t = 0; t < 1000 && !saw_end; ++t) {
    std::vector<float> obs_before = buf.obs;
    envs.Step(pool, {actions.data(), 4, 3}, buf.view());
    for (int i = 0; i < 4; ++i) {
      const float* obs = &buf.obs[i * 11];
      const float* final_obs = &buf.final_obs[i * 11];
      if (buf.terminated[i]) {
        saw_end = true;
        EXPECT_EQ(envs.episode_step(i), 0);
        EXPECT_EQ(envs.counters(i).episodes, 1);
        // final_obs is the unhealthy last state; obs is a fresh reset near qpos0.
        const bool final_unhealthy = final_obs[0] <= 0.7f || std::abs(final_obs[1]) >= 0.2f;
        EXPECT_TRUE(final_unhealthy);
        EXPECT_NEAR(obs[0], 1.25f, 0.0051f);
        for (int k = 1; k < 11; ++k) EXPECT_LE(std::abs(obs[k]), 0.0051f) << k;
        // The new episode's obs is exactly what the env's own state says.
        const mjData* d = DataOf(envs.env(i));
        EXPECT_EQ(obs[0], static_cast<float>(d->qpos[1]));
        EXPECT_EQ(d->time, 0.0);
      } else {
        saw_continue = true;
        EXPECT_EQ(0, std::memcmp(obs, final_obs, sizeof(float) * 11));
        EXPECT_NE(0, std::memcmp(obs, &obs_before[i * 11], sizeof(float) * 11));
      }
    }
  }
  EXPECT_TRUE(saw_end);
  EXPECT_TRUE(saw_continue);
}

TEST(VecEnv, TruncatesAtTheTimeLimit) {
  auto task = MakeTask("cartpole-swingup");
  VecEnv envs(task, {.num_envs = 3, .seed = 1});
  core::ThreadPool pool(1);
  StepBuffers buf(envs);
  envs.Reset(pool, buf.obs_view());
  std::vector<float> actions(3, 0.3f);
  for (int t = 1; t <= 2000; ++t) {
    envs.Step(pool, {actions.data(), 3, 1}, buf.view());
    for (int i = 0; i < 3; ++i) {
      ASSERT_EQ(buf.truncated[i], t % 1000 == 0) << t;
      ASSERT_EQ(buf.terminated[i], 0);
      ASSERT_EQ(envs.episode_step(i), t % 1000);
    }
  }
  EXPECT_EQ(envs.TotalCounters().episodes, 6);
  EXPECT_EQ(envs.TotalCounters().steps, 6000);
}

// Expects `fn` to throw core::Error of `kind` whose message contains `text`.
template <typename Fn>
void ExpectError(Fn fn, core::ErrorKind kind, const std::string& text) {
  try {
    fn();
    ADD_FAILURE() << "no error thrown; expected: " << text;
  } catch (const core::Error& e) {
    EXPECT_EQ(e.kind(), kind) << e.what();
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
  }
}

// A checkpoint whose per-env records disagree is refused before any env changes: every env's
// record is (episode_step, steps, ...) as int64, and all envs share one step count.
TEST(VecEnvCheckpoint, RefusesInconsistentEnvRecordsAndChangesNothing) {
  const auto dir = std::filesystem::temp_directory_path();
  const auto saved = dir / ("pbac_vecenv_rec_" + std::to_string(::getpid()) + ".pbac");
  const auto bad = dir / ("pbac_vecenv_rec_bad_" + std::to_string(::getpid()) + ".pbac");
  constexpr int kEnvs = 3;
  auto task = MakeTask("reacher-easy");
  core::ThreadPool pool(1);
  VecEnv a(task, {.num_envs = kEnvs, .seed = 4});
  StepBuffers buf(a);
  a.Reset(pool, buf.obs_view());
  std::vector<float> actions(kEnvs * 2, 0.3f);
  for (int t = 0; t < 7; ++t) a.Step(pool, {actions.data(), kEnvs, 2}, buf.view());
  {
    core::CheckpointWriter w;
    a.SaveState(w, "envs");
    w.Commit(saved);
  }
  const auto reader = core::CheckpointReader::Open(saved);
  std::vector<std::byte> slots = reader.ReadAll("envs.slots");
  const size_t record_bytes = slots.size() / kEnvs;
  auto field = [&](int env, int k) {
    int64_t v;
    std::memcpy(&v, &slots[env * record_bytes + 8 * k], 8);
    return v;
  };
  ASSERT_EQ(field(2, 0), 7);  // episode step
  ASSERT_EQ(field(2, 1), 7);  // steps
  auto refused_with = [&](int env, int k, int64_t value, const std::string& message) {
    std::vector<std::byte> tampered = slots;
    std::memcpy(&tampered[env * record_bytes + 8 * k], &value, 8);
    core::CheckpointWriter w;
    for (const char* name : {"envs.shape", "envs.last_obs", "envs.instances"}) {
      w.AddCopy(name, reader.ReadAll(name));
    }
    w.AddCopy("envs.slots", tampered);
    w.Commit(bad);
    VecEnv b(task, {.num_envs = kEnvs, .seed = 4});
    StepBuffers buf_b(b);
    b.Reset(pool, buf_b.obs_view());
    const double time_before = DataOf(b.env(0))->time;
    ExpectError([&] { b.LoadState(core::CheckpointReader::Open(bad), "envs"); },
                core::ErrorKind::kInputData, message);
    EXPECT_EQ(b.episode_step(0), 0);
    EXPECT_EQ(b.counters(0).steps, 0);
    EXPECT_EQ(DataOf(b.env(0))->time, time_before);
  };
  refused_with(2, 1, 8, "env 2 has 8 steps and env 0 7; expected one count");
  refused_with(1, 0, 1000, "env 1 is at episode step 1000 of 1000");
  refused_with(0, 1, 5, "env 0 has 5 steps but is at episode step 7");
  // The untampered file loads, with the shared step count.
  VecEnv c(task, {.num_envs = kEnvs, .seed = 4});
  EXPECT_EQ(c.LoadState(reader, "envs"), 0);
  for (int i = 0; i < kEnvs; ++i) {
    EXPECT_EQ(c.counters(i).steps, 7);
    EXPECT_EQ(c.episode_step(i), 7);
  }
  std::filesystem::remove(saved);
  std::filesystem::remove(bad);
}

TEST(VecEnv, RejectsBadActionsBeforeTouchingAnyEnv) {
  auto task = MakeTask("hopper");
  VecEnv envs(task, {.num_envs = 8, .seed = 1});
  core::ThreadPool pool(2);
  StepBuffers buf(envs);
  std::vector<float> actions(8 * 3, 0.1f);
  ExpectError([&] { envs.Step(pool, {actions.data(), 8, 3}, buf.view()); },
              core::ErrorKind::kUsage, "Step called before Reset");
  envs.Reset(pool, buf.obs_view());
  ExpectError([&] { envs.Step(pool, {actions.data(), 7, 3}, buf.view()); },
              core::ErrorKind::kUsage, "action batch has 7 rows, expected 8");
  ExpectError([&] { envs.Step(pool, {actions.data(), 6, 4}, buf.view()); },
              core::ErrorKind::kUsage, "action batch has 6 rows");
  ExpectError([&] { envs.Step(pool, {actions.data(), 8, 2}, buf.view()); },
              core::ErrorKind::kUsage, "2 values per env, expected act_dim 3");
  // Both signs of NaN and Inf, and the first float beyond the 1e10 bound either way.
  const float inf = std::numeric_limits<float>::infinity();
  const float bad_values[] = {std::numeric_limits<float>::quiet_NaN(),
                              -std::numeric_limits<float>::quiet_NaN(), inf, -inf, -1e30f,
                              std::nextafter(1e10f, inf), -std::nextafter(1e10f, inf)};
  for (float bad : bad_values) {
    actions[5 * 3 + 1] = bad;
    ExpectError([&] { envs.Step(pool, {actions.data(), 8, 3}, buf.view()); },
                core::ErrorKind::kNumerical, "env 5: action[1] = ");
    // The first bad entry in row order is the one named.
    actions[6 * 3 + 0] = bad;
    ExpectError([&] { envs.Step(pool, {actions.data(), 8, 3}, buf.view()); },
                core::ErrorKind::kNumerical, "env 5: action[1] = ");
    actions[6 * 3 + 0] = 0.1f;
  }
  actions[5 * 3 + 1] = 0.1f;
  actions[7 * 3 + 2] = std::nextafter(1e10f, inf);
  ExpectError([&] { envs.Step(pool, {actions.data(), 8, 3}, buf.view()); },
              core::ErrorKind::kNumerical, "env 7: action[2] = ");
  actions[7 * 3 + 2] = 0.1f;
  StepOutput aliased = buf.view();
  aliased.final_obs = aliased.obs;
  ExpectError([&] { envs.Step(pool, {actions.data(), 8, 3}, aliased); }, core::ErrorKind::kUsage,
              "distinct");
  // None of the refused calls reached MuJoCo.
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(DataOf(envs.env(i))->time, 0.0);
    EXPECT_EQ(DataOf(envs.env(i))->ctrl[0], 0.0);
    EXPECT_EQ(envs.counters(i).steps, 0);
  }
  EXPECT_NO_THROW(envs.Step(pool, {actions.data(), 8, 3}, buf.view()));
}

TEST(VecEnv, ClipsOutOfRangeActionsAndCountsThem) {
  auto task = MakeTask("hopper");
  auto run = [&](float first_value, int64_t* clipped) {
    VecEnv envs(task, {.num_envs = 2, .seed = 9});
    core::ThreadPool pool(1);
    StepBuffers buf(envs);
    envs.Reset(pool, buf.obs_view());
    std::vector<float> actions = {first_value, 0.5f, -0.5f, -3.0f, 0.0f, 1.0f};
    envs.Step(pool, {actions.data(), 2, 3}, buf.view());
    *clipped = envs.TotalCounters().clipped_action_values;
    EXPECT_EQ(DataOf(envs.env(0))->ctrl[0], std::clamp(double{first_value}, -1.0, 1.0));
    EXPECT_EQ(DataOf(envs.env(1))->ctrl[0], -1.0);
    return buf.final_obs;
  };
  int64_t clipped_high = 0, clipped_one = 0;
  const auto with_high = run(1.5f, &clipped_high);
  const auto with_one = run(1.0f, &clipped_one);
  EXPECT_EQ(clipped_high, 2);  // 1.5 and -3.0
  EXPECT_EQ(clipped_one, 1);   // -3.0 only
  EXPECT_EQ(with_high, with_one);
  // The largest accepted magnitudes, 1e10 either way, are clipped like any other.
  int64_t clipped_max = 0, clipped_min = 0;
  EXPECT_EQ(run(1e10f, &clipped_max), with_one);
  EXPECT_EQ(run(-1e10f, &clipped_min), run(-1.0f, &clipped_one));
  EXPECT_EQ(clipped_max, 2);
  EXPECT_EQ(clipped_min, 2);
}

TEST(VecEnv, HugeVelocityIsAPhysicsFaultToo) {
  auto task = MakeTask("cartpole-swingup");
  VecEnv envs(task, {.num_envs = 2, .seed = 5});
  core::ThreadPool pool(1);
  StepBuffers buf(envs);
  envs.Reset(pool, buf.obs_view());
  DataOf(envs.env(0))->qvel[1] = 1e11;  // beyond mjMAXVAL: MuJoCo resets silently
  std::vector<float> actions(2, 0.0f);
  envs.Step(pool, {actions.data(), 2, 1}, buf.view());
  EXPECT_EQ(buf.physics_reset[0], 1);
  EXPECT_EQ(buf.physics_reset[1], 0);
  EXPECT_EQ(envs.counters(0).physics_resets, 1);
}

TEST(VecEnv, BadVelocityIsAPhysicsFaultWhenTheStepStartsWithMjStep2) {
  // Reacher's first substep is mj_step2, which checks no velocity itself: the fault must still
  // be caught (by its acceleration check or by the post-step mj_step1's checks).
  for (double bad : {1e11, std::numeric_limits<double>::quiet_NaN()}) {
    auto task = MakeTask("reacher-hard");
    VecEnv envs(task, {.num_envs = 2, .seed = 5});
    core::ThreadPool pool(1);
    StepBuffers buf(envs);
    envs.Reset(pool, buf.obs_view());
    DataOf(envs.env(1))->qvel[0] = bad;
    std::vector<float> actions(4, 0.0f);
    envs.Step(pool, {actions.data(), 2, 2}, buf.view());
    EXPECT_EQ(buf.physics_reset[0], 0) << bad;
    EXPECT_EQ(buf.physics_reset[1], 1) << bad;
    for (float x : buf.obs) EXPECT_TRUE(std::isfinite(x)) << bad;
  }
}

// dm_control's legacy step (mj_step2 first, for Euler models) must give exactly what the
// spec's C++ equivalent gives: mj_step x n_sub_steps, then mj_step1.
TEST(MujocoTask, DmcStepEqualsMjStepsThenStep1BitForBit) {
  for (auto [id, step2_first] : {std::pair{"reacher-hard", true}, std::pair{"ball_in_cup-catch", true},
                                 std::pair{"cartpole-swingup", false}}) {
    auto task = testing::MakeMujocoTask(id);
    EXPECT_EQ(task->first_substep_is_step2(), step2_first) << id;
    const mjModel& m = task->model();
    DataPtr ours = MakeData(m), reference = MakeData(m);
    core::RngStream rng_a(3, core::StreamPurpose::kTest, 0), rng_b(3, core::StreamPurpose::kTest, 0);
    std::vector<float> obs(task->spec().obs_dim);
    task->Reset(ours.get(), rng_a, obs.data());
    task->Reset(reference.get(), rng_b, obs.data());
    core::RngStream action_rng(4, core::StreamPurpose::kTest, 0);
    for (int t = 0; t < 300; ++t) {
      for (int j = 0; j < m.nu; ++j) {
        ours->ctrl[j] = reference->ctrl[j] = action_rng.Uniform(-1, 1);
      }
      ASSERT_TRUE(task->AdvancePhysics(ours.get())) << id;
      for (int k = 0; k < task->spec().frame_skip; ++k) mj_step(&m, reference.get());
      mj_step1(&m, reference.get());
      ASSERT_TRUE(DerivedFieldsEqual(m, *ours, *reference)) << id << " differs at step " << t;
    }
  }
  EXPECT_FALSE(testing::MakeMujocoTask("hopper")->first_substep_is_step2());
}

TEST(VecEnv, CapacityOverflowWarningIsAPhysicsFault) {
  // MuJoCo drops contacts when the model's nconmax is exceeded and only bumps a counter.
  auto task = MakeTask("hopper");
  VecEnv envs(task, {.num_envs = 2, .seed = 5});
  core::ThreadPool pool(1);
  StepBuffers buf(envs);
  envs.Reset(pool, buf.obs_view());
  DataOf(envs.env(1))->warning[mjWARN_CONTACTFULL].number = 1;
  std::vector<float> actions(6, 0.0f);
  envs.Step(pool, {actions.data(), 2, 3}, buf.view());
  EXPECT_EQ(buf.physics_reset[0], 0);
  EXPECT_EQ(buf.physics_reset[1], 1);
  EXPECT_EQ(buf.truncated[1], 1);
  // The reset cleared the counter: the next step is normal.
  envs.Step(pool, {actions.data(), 2, 3}, buf.view());
  EXPECT_EQ(buf.physics_reset[1], 0);
  EXPECT_EQ(envs.TotalCounters().physics_resets, 1);
}

TEST(VecEnv, RejectsBadConfigAndBuffers) {
  auto task = MakeTask("hopper");
  ExpectError([&] { VecEnv envs(task, {.num_envs = 0}); }, core::ErrorKind::kUsage,
              "env.num_envs = 0: expected an integer >= 1");
  VecEnv envs(task, {.num_envs = 2});
  core::ThreadPool pool(1);
  std::vector<float> small(11);
  ExpectError([&] { envs.Reset(pool, {small.data(), 1, 11}); }, core::ErrorKind::kUsage,
              "observation buffer is 1x11, expected 2x11");
}

TEST(Registry, IdsAreUnique) {
  const auto ids = TaskIds();
  EXPECT_GE(ids.size(), 22u);  // at least the tasks of this writing; a new one needs no edit here
  EXPECT_EQ(std::set<std::string>(ids.begin(), ids.end()).size(), ids.size()) << "an id twice";
}

TEST_P(EveryTask, BuildsWithConsistentSpec) {
  const std::string& id = GetParam();
  auto task = MakeTask(id);
  EXPECT_EQ(task->spec().id, id);
  EXPECT_GT(task->spec().obs_dim, 0);
  EXPECT_GT(task->spec().dt(), 0);
  // A reset observation has the declared size and is finite.
  auto env = task->MakeInstance();
  core::RngStream rng(1, core::StreamPurpose::kTest, 0);
  std::vector<float> obs(task->spec().obs_dim + 1, 12345.0f);
  env->Reset(rng, obs.data());
  for (int k = 0; k < task->spec().obs_dim; ++k) EXPECT_TRUE(std::isfinite(obs[k]));
  EXPECT_EQ(obs.back(), 12345.0f) << "wrote past obs_dim";
}

// Under random actions, through the time limit: outputs stay finite (rows a physics fault reset
// aside), an episode never outlasts spec().max_episode_steps, one that reaches it ends there, and
// only the time limit truncates.
TEST_P(EveryTask, EpisodesEndByTheTimeLimitWithFiniteOutputs) {
  const std::string& id = GetParam();
  auto task = MakeTask(id);
  const TaskSpec& spec = task->spec();
  constexpr int kEnvs = 2;
  core::ThreadPool pool(1);
  VecEnv envs(task, {.num_envs = kEnvs, .seed = 9});
  StepBuffers buf(envs);
  envs.Reset(pool, buf.obs_view());
  std::vector<float> actions(static_cast<size_t>(kEnvs) * spec.act_dim);
  core::RngStream action_rng(9, core::StreamPurpose::kTest, 3);
  std::vector<int> length(kEnvs, 0);
  int ended = 0;
  for (int t = 0; t < spec.max_episode_steps + 1; ++t) {
    FillActions(action_rng, actions);
    envs.Step(pool, {actions.data(), kEnvs, spec.act_dim}, buf.view());
    for (int i = 0; i < kEnvs; ++i) {
      ++length[i];
      const bool end = buf.terminated[i] || buf.truncated[i];
      if (!buf.physics_reset[i]) {
        ASSERT_TRUE(std::isfinite(buf.reward[i])) << "step " << t << " env " << i;
        for (int k = 0; k < spec.obs_dim; ++k) {
          ASSERT_TRUE(std::isfinite(buf.obs[size_t(i) * spec.obs_dim + k])) << t << " " << i;
          if (end) {
            ASSERT_TRUE(std::isfinite(buf.final_obs[size_t(i) * spec.obs_dim + k])) << t << " " << i;
          }
        }
      }
      ASSERT_LE(length[i], spec.max_episode_steps) << "env " << i << " outlasted the time limit";
      if (buf.truncated[i]) EXPECT_EQ(length[i], spec.max_episode_steps) << "env " << i;
      if (length[i] == spec.max_episode_steps) EXPECT_TRUE(end) << "env " << i;
      if (end) {
        length[i] = 0;
        ++ended;
      }
    }
  }
  EXPECT_GE(ended, kEnvs);  // every env ended at least one episode
}

// StepOutput::success is optional: every task's other outputs are byte-identical with and
// without it; only tasks with has_success (the Meta-World ones) write anything but 0, and those
// report success exactly where the reward is success - 1 = 0.
TEST_P(EveryTask, SuccessBufferIsOptionalAndOnlyTasksWithASuccessNotionSetIt) {
  const std::string& id = GetParam();
  auto task = MakeTask(id);
  EXPECT_EQ(task->spec().has_success, id.starts_with("metaworld-"));
  constexpr int kEnvs = 3, kSteps = 40;
  core::ThreadPool pool(2);
  VecEnv with(task, {.num_envs = kEnvs, .seed = 4}), without(task, {.num_envs = kEnvs, .seed = 4});
  StepBuffers with_buf(with), without_buf(without);
  with.Reset(pool, with_buf.obs_view());
  without.Reset(pool, without_buf.obs_view());
  std::vector<float> actions(static_cast<size_t>(kEnvs) * task->spec().act_dim);
  core::RngStream action_rng(4, core::StreamPurpose::kTest, 7);
  Trace a, b;
  std::vector<uint8_t> success(kEnvs, 7);
  for (int t = 0; t < kSteps; ++t) {
    FillActions(action_rng, actions);
    StepOutput out = with_buf.view();
    out.success = success.data();
    with.Step(pool, {actions.data(), kEnvs, task->spec().act_dim}, out);
    without.Step(pool, {actions.data(), kEnvs, task->spec().act_dim}, without_buf.view());
    Append(a, with_buf);
    Append(b, without_buf);
    for (int i = 0; i < kEnvs; ++i) {
      ASSERT_LE(success[i], 1) << t << " " << i;  // written every step
      if (task->spec().has_success) {
        EXPECT_EQ(success[i] == 1, with_buf.reward[i] == 0.0f) << t << " " << i;
      } else {
        EXPECT_EQ(success[i], 0) << t << " " << i;
      }
    }
  }
  EXPECT_TRUE(BytesEqual(a, b));
}

TEST(Registry, UnknownIdNamesTheClosestAndTheKnownOnes) {
  ExpectError([] { MakeTask("hoper"); }, core::ErrorKind::kUsage,
              "unknown env 'hoper'; did you mean 'hopper'?; known envs: hopper, hopper-sparse");
  ExpectError([] { MakeTask("hopper", {.delay = std::nan("")}); }, core::ErrorKind::kUsage,
              "env.delay = nan");
  ExpectError([] { MakeTask("hopper", {.ctrl_cost_weight = -1.0}); }, core::ErrorKind::kUsage,
              "env.ctrl_cost_weight = -1: expected a finite value >= 0");
}

TEST(MujocoModel, CompileErrorsAreInputDataErrorsWithMujocosMessage) {
  ExpectError([] { CompileModel("broken.xml", "<mujoco><worldbody><geom size='a'/>"); },
              core::ErrorKind::kInputData, "cannot compile model broken.xml");
  ExpectError(
      [] {
        CompileModel("limits.xml",
                     "<mujoco><worldbody><body><joint type='hinge' range='0 1'/>"
                     "<geom size='0.1'/></body></worldbody></mujoco>");
      },
      core::ErrorKind::kInputData, "limits.xml");
  auto task = MakeTask("hopper");
  EXPECT_FALSE(std::filesystem::exists("MUJOCO_LOG.TXT"));
}

}  // namespace
}  // namespace pbac::vecenv
