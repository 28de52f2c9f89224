// core/checkpoint_store.h: keep-last pruning, the `latest` pointer, fallback past damaged or
// truncated newer checkpoints (saying why), stale temp files from killed writers.
#include "core/checkpoint_store.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"

namespace pbac::core {
namespace {

namespace fs = std::filesystem;

class CheckpointStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("pbac_store_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A checkpoint whose one section holds `step` repeated (so files differ).
  fs::path SaveStep(const CheckpointStore& store, int64_t step) {
    const std::vector<int64_t> payload(100, step);
    CheckpointWriter w;
    AddArray(w, "payload", std::span<const int64_t>(payload));
    return store.Save(w, step);
  }
  static int64_t PayloadOf(const fs::path& path) {
    std::vector<int64_t> payload(100);
    ReadArray(CheckpointReader::Open(path), "payload", std::span<int64_t>(payload));
    return payload[0];
  }
  std::string ReadText(const fs::path& p) {
    std::ifstream in(p);
    return {std::istreambuf_iterator<char>(in), {}};
  }

  fs::path dir_;
};

TEST_F(CheckpointStoreTest, KeepsTheNewestAndPointsLatestAtIt) {
  const CheckpointStore store(dir_, 2);
  for (int64_t step : {100, 200, 300, 400, 1000}) SaveStep(store, step);
  const std::vector<fs::path> all = store.List();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].filename(), "ckpt_000000001000.pbac");  // numeric order, not text order
  EXPECT_EQ(all[1].filename(), "ckpt_000000000400.pbac");
  EXPECT_EQ(ReadText(dir_ / "latest"), "ckpt_000000001000.pbac\n");
  const auto found = store.FindNewestValid();
  ASSERT_TRUE(found.path.has_value());
  EXPECT_EQ(PayloadOf(*found.path), 1000);
  EXPECT_TRUE(found.refused.empty());
}

TEST_F(CheckpointStoreTest, FallsBackPastDamagedAndTruncatedNewerCheckpointsSayingWhy) {
  const CheckpointStore store(dir_, 3);
  SaveStep(store, 10);
  const fs::path middle = SaveStep(store, 20);
  const fs::path newest = SaveStep(store, 30);
  // The newest is truncated (killed while copying it elsewhere), the middle one bit-flipped.
  fs::resize_file(newest, fs::file_size(newest) - 5);
  {
    std::fstream f(middle, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(-3, std::ios::end);
    f.put('\x7f');
  }
  const auto found = store.FindNewestValid();
  ASSERT_TRUE(found.path.has_value());
  EXPECT_EQ(PayloadOf(*found.path), 10);
  ASSERT_EQ(found.refused.size(), 2u);
  EXPECT_NE(found.refused[0].find("ckpt_000000000030.pbac is truncated (section 'payload'"),
            std::string::npos)
      << found.refused[0];
  EXPECT_NE(found.refused[1].find("ckpt_000000000020.pbac is damaged (section 'payload' CRC"),
            std::string::npos)
      << found.refused[1];
}

TEST_F(CheckpointStoreTest, NothingValidAndEmptyFolder) {
  const CheckpointStore store(dir_, 2);
  EXPECT_FALSE(store.FindNewestValid().path.has_value());  // the folder does not exist yet
  const fs::path only = SaveStep(store, 5);
  std::ofstream(only, std::ios::trunc).put('x');
  const auto found = store.FindNewestValid();
  EXPECT_FALSE(found.path.has_value());
  ASSERT_EQ(found.refused.size(), 1u);
  EXPECT_NE(found.refused[0].find("truncated"), std::string::npos) << found.refused[0];
}

TEST_F(CheckpointStoreTest, SaveRemovesTempFilesOfKilledWritersAndIgnoresOtherFiles) {
  const CheckpointStore store(dir_, 2);
  SaveStep(store, 1);
  std::ofstream(dir_ / ".ckpt_000000000002.pbac.tmp.12345").put('x');
  std::ofstream(dir_ / ".latest.tmp.999").put('x');
  std::ofstream(dir_ / "notes.txt").put('x');
  std::ofstream(dir_ / "ckpt_12x.pbac").put('x');  // not a checkpoint name
  SaveStep(store, 2);
  EXPECT_FALSE(fs::exists(dir_ / ".ckpt_000000000002.pbac.tmp.12345"));
  EXPECT_FALSE(fs::exists(dir_ / ".latest.tmp.999"));
  EXPECT_TRUE(fs::exists(dir_ / "notes.txt"));
  EXPECT_EQ(store.List().size(), 2u);
}

}  // namespace
}  // namespace pbac::core
