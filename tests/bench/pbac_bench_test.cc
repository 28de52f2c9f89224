// pbac-bench end to end, as a user runs it: a tiny sweep writes a JSON array, a CSV with a header
// and one row per point, and a PNG; env and train print one --json object each, with the keys of
// the documented schema (README.md, pbac-bench).
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class PbacBenchTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("pbac_bench_test_" + std::to_string(getpid()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs pbac-bench with `args`; returns its stdout, expects exit code 0.
  std::string Run(const std::string& args) {
    const fs::path out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    const std::string command = std::string(PBAC_BENCH_BINARY) + " " + args + " >" +
                                out.string() + " 2>" + err.string();
    const int rc = std::system(command.c_str());
    EXPECT_EQ(rc, 0) << command << "\n" << ReadFile(err);
    return ReadFile(out);
  }

  static void ExpectStat(const json& s, const char* what) {
    ASSERT_TRUE(s.is_object()) << what;
    EXPECT_GT(s["min"].get<double>(), 0) << what;
    EXPECT_LE(s["min"].get<double>(), s["median"].get<double>()) << what;
    EXPECT_LE(s["median"].get<double>(), s["max"].get<double>()) << what;
  }
  static void ExpectMachine(const json& p) {
    for (const char* key : {"cpu", "hardware_threads", "isa", "threads", "mujoco", "gemm",
                            "kernels", "tbb", "compiler", "build_type", "build_flags"}) {
      EXPECT_TRUE(p["machine"].contains(key)) << key;
    }
  }

  fs::path dir_;
};

TEST_F(PbacBenchTest, TinyUpdateSweepWritesJsonCsvAndPng) {
  const fs::path out = dir_ / "sweep";
  const std::string table = Run(
      "sweep --bench update --env pendulum --num-critics 2,3 --width 16 --batch-size 8 "
      "--repetitions 2 --min-time 0.01 --warmup 0.01 --out " + out.string());
  EXPECT_NE(table.find("machine: "), std::string::npos) << table;
  EXPECT_NE(table.find("ratio_to_floor"), std::string::npos) << table;

  const json points = json::parse(ReadFile(out / "sweep.json"));
  ASSERT_TRUE(points.is_array());
  ASSERT_EQ(points.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const json& p = points[i];
    for (const char* key : {"bench", "env", "agent", "num_critics", "batch_size", "threads",
                            "updates_per_s", "ratio_to_floor", "phases", "machine"}) {
      EXPECT_TRUE(p.contains(key)) << key;
    }
    EXPECT_EQ(p["bench"], "update");
    EXPECT_EQ(p["env"], "pendulum");
    EXPECT_EQ(p["agent"], "pbac");
    EXPECT_EQ(p["num_critics"], 2 + i);
    EXPECT_EQ(p["batch_size"], 8);
    EXPECT_EQ(p["width"], 16);
    EXPECT_EQ(p["threads"], 1);
    ExpectStat(p["updates_per_s"], "updates_per_s");
    ExpectStat(p["ratio_to_floor"], "ratio_to_floor");
    for (const char* phase : {"target", "critic_forward", "critic_loss", "critic_backward",
                              "actor", "optimizers", "polyak"}) {
      EXPECT_TRUE(p["phases"].contains(phase)) << phase;
    }
    ExpectMachine(p);
  }

  // CSV: a header and one row per point, every row as wide as the header.
  std::istringstream csv(ReadFile(out / "sweep.csv"));
  std::vector<std::string> lines;
  for (std::string line; std::getline(csv, line);) lines.push_back(line);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0].rfind("bench,env,agent,num_critics,batch_size,width,num_envs,threads,", 0), 0u)
      << lines[0];
  EXPECT_NE(lines[0].find("updates_per_s_median"), std::string::npos);
  EXPECT_NE(lines[0].find("phase_critic_forward_ms"), std::string::npos);
  EXPECT_EQ(lines[1].rfind("update,pendulum,pbac,2,8,16,", 0), 0u) << lines[1];
  EXPECT_EQ(lines[2].rfind("update,pendulum,pbac,3,8,16,", 0), 0u) << lines[2];

  // PNG: signature, then IHDR with the image size.
  const std::string png = ReadFile(out / "sweep.png");
  ASSERT_GE(png.size(), 33u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_EQ(png.substr(12, 4), "IHDR");
  auto be32 = [&](size_t at) {
    return (uint32_t(uint8_t(png[at])) << 24) | (uint32_t(uint8_t(png[at + 1])) << 16) |
           (uint32_t(uint8_t(png[at + 2])) << 8) | uint32_t(uint8_t(png[at + 3]));
  };
  EXPECT_EQ(be32(8), 13u);
  EXPECT_GE(be32(16), 600u);  // width
  EXPECT_GE(be32(20), 400u);  // height
}

TEST_F(PbacBenchTest, SweepJsonOnStdoutIsTheArray) {
  const json points = json::parse(Run(
      "sweep --bench env --env cartpole-swingup --num-envs 1,2 --repetitions 2 --min-time 0.01 "
      "--warmup 0 --json --out " + (dir_ / "sweep").string()));
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points, json::parse(ReadFile(dir_ / "sweep" / "sweep.json")));
  for (const json& p : points) {
    ExpectStat(p["env_steps_per_s"], "env_steps_per_s");
    ExpectStat(p["ratio_to_raw"], "ratio_to_raw");
  }
}

TEST_F(PbacBenchTest, EnvOnAnAnalyticTaskHasNoRawRatio) {
  const json p = json::parse(
      Run("env --env pendulum --num-envs 2 --repetitions 2 --min-time 0.01 --warmup 0 --json"));
  EXPECT_EQ(p["bench"], "env");
  EXPECT_EQ(p["num_envs"], 2);
  ExpectStat(p["env_steps_per_s"], "env_steps_per_s");
  EXPECT_TRUE(p["ratio_to_raw"].is_null());
  EXPECT_NE(p["ratio_to_raw_note"].get<std::string>().find("analytic"), std::string::npos);
  EXPECT_TRUE(p["phases"].contains("vecenv_step"));
  ExpectMachine(p);
}

TEST_F(PbacBenchTest, TrainReportsThePhaseBreakdown) {
  const json p = json::parse(
      Run("train --env pendulum --steps 300 --warmup-steps 100 --num-critics 2 --width 16 "
          "--batch-size 16 --eval-episodes 1 --repetitions 1 --warmup 0 --json"));
  EXPECT_EQ(p["bench"], "train");
  ExpectStat(p["env_steps_per_s"], "env_steps_per_s");
  EXPECT_EQ(p["updates"], 200);
  for (const char* phase : {"env", "act", "buffer", "update", "eval", "logging"}) {
    EXPECT_TRUE(p["phases"].contains(phase)) << phase;
    EXPECT_TRUE(p["phase_share"].contains(phase)) << phase;
  }
  ExpectMachine(p);
}

// `update --agent NAME` for every algorithm pbac train knows (the list comes from pbac train
// itself): updates/s, the floor of the agent's own GEMMs, a ratio, every phase; the agent's
// critic count where it has one (null for SUNRISE, whose 2 critics per member are fixed).
TEST_F(PbacBenchTest, UpdateMeasuresEveryAlgorithm) {
  const std::string help = Run("update --help");
  for (const char* agent : {"pbac", "sac", "redq", "td3", "drnd", "bootdqnp", "ben", "sunrise"}) {
    SCOPED_TRACE(agent);
    EXPECT_NE(help.find(agent), std::string::npos) << "--agent help lists it";
    const json p = json::parse(Run(std::string("update --agent ") + agent +
                                   " --env pendulum --width 8 --batch-size 16 --repetitions 1 "
                                   "--min-time 0.01 --warmup 0 --json"));
    EXPECT_EQ(p["agent"], agent);
    EXPECT_EQ(p["batch_size"], 16);
    ExpectStat(p["updates_per_s"], "updates_per_s");
    ExpectStat(p["floor_updates_per_s"], "floor_updates_per_s");
    ExpectStat(p["ratio_to_floor"], "ratio_to_floor");
    for (const char* phase : {"target", "critic_forward", "critic_loss", "critic_backward", "actor",
                              "optimizers", "polyak", "auxiliary"}) {
      EXPECT_TRUE(p["phases"].contains(phase)) << phase;
    }
    EXPECT_GT(p["floor_phases"]["critic_backward"].get<double>(), 0);
    if (std::string(agent) == "sunrise") {
      EXPECT_TRUE(p["num_critics"].is_null());
    } else {
      EXPECT_GE(p["num_critics"].get<int>(), 2);
    }
  }
  // The FMA peaks, the shares of the best one, and the thread model on request.
  const json pbac = json::parse(Run("update --agent pbac --env pendulum --width 8 --batch-size 16 "
                                    "--repetitions 1 --min-time 0.01 --warmup 0 --json "
                                    "--model-threads 1,4,16"));
  if (!pbac["peak_gflops"].empty()) {
    double best = 0;
    for (const auto& [isa, gflops] : pbac["peak_gflops"].items()) {
      EXPECT_GT(gflops.get<double>(), 1.0) << isa;
      best = std::max(best, gflops.get<double>());
    }
    EXPECT_NEAR(pbac["share_of_peak"]["median"].get<double>(),
                pbac["gflops"]["median"].get<double>() / best, 1e-9);
    EXPECT_NEAR(pbac["floor_share_of_peak"]["median"].get<double>(),
                pbac["floor_gflops"]["median"].get<double>() / best, 1e-9);
  }
  const json& model = pbac["thread_model"];
  ASSERT_EQ(model["points"].size(), 3u);
  EXPECT_NEAR(model["points"][0]["speedup"].get<double>(), 1.0, 1e-9);  // serial = wall - chunks
  double last = 0;
  for (const json& point : model["points"]) {
    EXPECT_GE(point["speedup"].get<double>(), last);
    EXPECT_LE(point["speedup"].get<double>(), point["threads"].get<int>() + 1e-9);
    last = point["speedup"].get<double>();
  }
  EXPECT_GE(model["regions_per_update"].get<double>(), 1.0);

  const json drnd = json::parse(Run("update --agent drnd --env pendulum --width 8 --batch-size 16 "
                                    "--repetitions 1 --min-time 0.01 --warmup 0 --json"));
  EXPECT_GT(drnd["phases"]["auxiliary"].get<double>(), 0);  // the predictor step
  EXPECT_GT(drnd["floor_phases"]["auxiliary"].get<double>(), 0);
}

}  // namespace
