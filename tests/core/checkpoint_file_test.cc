// core/checkpoint_file.h: round trip, every truncation offset, random bit flips, foreign and
// future-version files, absurd sizes with valid CRCs, atomic replacement, disk full (EFBIG under
// RLIMIT_FSIZE). ecosystem.md §3.2 rows K1, K2, K3, K5, F1 (container level), X1.
#include <sys/resource.h>
#include <unistd.h>
#include <zlib.h>

#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/checkpoint_file.h"
#include "core/error.h"
#include "core/rng.h"

namespace pbac::core {
namespace {

namespace fs = std::filesystem;

class CheckpointFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("pbac_ckpt_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A small checkpoint: three sections, one empty, with recognisable contents.
  fs::path WriteSample(const std::string& name = "sample.pbac") {
    CheckpointWriter w;
    AddArray(w, "critic.params", std::span<const float>(floats_));
    w.AddCopy("empty", {});
    counters_ = {7, 11, 1ull << 40};
    AddArray(w, "trainer.counters", std::span<const uint64_t>(counters_));
    const fs::path path = dir_ / name;
    w.Commit(path);
    return path;
  }
  std::vector<char> Bytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
  }
  void Store(const fs::path& p, const std::vector<char>& bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  // Opens and reads every section; returns the error (kind and message) or nothing.
  std::optional<Error> LoadError(const fs::path& p) {
    try {
      const CheckpointReader r = CheckpointReader::Open(p);
      for (const auto& s : r.sections()) r.ReadAll(s.name);
      return std::nullopt;
    } catch (const Error& e) {
      return e;
    }
  }

  fs::path dir_;
  std::vector<uint64_t> counters_;
  std::vector<float> floats_ = {1.5f, -2.25f, 3.0f, 0.0f, 1e-30f, -7.0f, 42.0f, 0.125f};
};

TEST_F(CheckpointFileTest, RoundTrip) {
  const fs::path path = WriteSample();
  const CheckpointReader r = CheckpointReader::Open(path);
  ASSERT_EQ(r.sections().size(), 3u);
  EXPECT_EQ(r.sections()[0].name, "critic.params");
  EXPECT_EQ(r.sections()[1].size, 0u);
  EXPECT_EQ(r.file_size(), fs::file_size(path));
  EXPECT_EQ(r.file_size(), 64u + 3 * 64 + 8 * 4 + 3 * 8);
  std::vector<float> back(floats_.size());
  ReadArray(r, "critic.params", std::span<float>(back));
  EXPECT_EQ(std::memcmp(back.data(), floats_.data(), sizeof(float) * back.size()), 0);
  EXPECT_TRUE(r.ReadAll("empty").empty());
  EXPECT_EQ(r.ReadAll("trainer.counters").size(), 24u);
  std::vector<uint64_t> counters(3);
  ReadArray(r, "trainer.counters", std::span<uint64_t>(counters));
  EXPECT_EQ(counters, counters_);
  CheckpointWriter values;
  const RngStream::State state{.block = 9, .buffer = {1, 2, 3, 4}, .used = 2};
  AddValue(values, "rng", state);
  values.Commit(dir_ / "values.pbac");
  const auto back_state =
      ReadValue<RngStream::State>(CheckpointReader::Open(dir_ / "values.pbac"), "rng");
  EXPECT_EQ(back_state.block, 9u);
  EXPECT_EQ(back_state.buffer[3], 4u);
  EXPECT_EQ(back_state.used, 2u);
  EXPECT_TRUE(r.Has("empty"));
  EXPECT_FALSE(r.Has("replay"));
  // No temp file is left behind: sample.pbac and values.pbac only.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) files += e.is_regular_file();
  EXPECT_EQ(files, 2);
}

TEST_F(CheckpointFileTest, MissingSectionAndWrongSizeAreRefused) {
  const CheckpointReader r = CheckpointReader::Open(WriteSample());
  try {
    r.ReadAll("replay");
    ADD_FAILURE() << "no throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInputData);
    EXPECT_NE(std::string(e.what()).find("no section 'replay'"), std::string::npos) << e.what();
  }
  std::vector<float> wrong(3);
  try {
    ReadArray(r, "critic.params", std::span<float>(wrong));
    ADD_FAILURE() << "no throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInputData);
    EXPECT_NE(std::string(e.what()).find("has 32 bytes, expected 12"), std::string::npos)
        << e.what();
  }
}

TEST_F(CheckpointFileTest, EveryTruncationIsRefusedNamingWhatIsCut) {
  const fs::path path = WriteSample();
  const std::vector<char> full = Bytes(path);
  const fs::path cut = dir_ / "cut.pbac";
  for (size_t size = 0; size < full.size(); ++size) {
    Store(cut, std::vector<char>(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(size)));
    const std::optional<Error> e = LoadError(cut);
    ASSERT_TRUE(e.has_value()) << "truncated at " << size << " was accepted";
    EXPECT_EQ(e->kind(), ErrorKind::kInputData) << size << ": " << e->what();
    const std::string msg = e->what();
    if (size == 0) {
      EXPECT_NE(msg.find("is empty"), std::string::npos) << msg;
    } else if (size >= 64 + 3 * 64) {
      // Past the table: the message names the section that is cut and both sizes.
      const std::string section = size < 64 + 3 * 64 + 32 ? "critic.params" : "trainer.counters";
      EXPECT_NE(msg.find("truncated (section '" + section + "', expected " +
                         std::to_string(full.size()) + " bytes, found " + std::to_string(size)),
                std::string::npos)
          << msg;
    } else {
      EXPECT_NE(msg.find("truncated"), std::string::npos) << msg;
    }
  }
}

TEST_F(CheckpointFileTest, RandomBitFlipsAreAllDetected) {
  const fs::path path = WriteSample();
  const std::vector<char> full = Bytes(path);
  const fs::path flipped = dir_ / "flipped.pbac";
  RngStream rng(7, StreamPurpose::kTest, 0);
  for (int trial = 0; trial < 1000; ++trial) {
    std::vector<char> bytes = full;
    const size_t byte = rng.UniformInt(bytes.size());
    bytes[byte] = static_cast<char>(bytes[byte] ^ (1 << rng.UniformInt(8)));
    Store(flipped, bytes);
    const std::optional<Error> e = LoadError(flipped);
    ASSERT_TRUE(e.has_value()) << "flip in byte " << byte << " was accepted";
    EXPECT_EQ(e->kind(), ErrorKind::kInputData) << e->what();
    const std::string msg = e->what();
    if (byte >= 64 + 3 * 64) {  // in the data: the CRC failure names the section
      const std::string section = byte < 64 + 3 * 64 + 32 ? "critic.params" : "trainer.counters";
      EXPECT_NE(msg.find("section '" + section + "' CRC mismatch"), std::string::npos) << msg;
    }
  }
}

TEST_F(CheckpointFileTest, ForeignZeroFilledAndOtherVersionsAreRefused) {
  const fs::path path = WriteSample();
  std::vector<char> bytes = Bytes(path);
  const auto expect = [&](const std::vector<char>& b, const std::string& text) {
    Store(dir_ / "bad.pbac", b);
    const std::optional<Error> e = LoadError(dir_ / "bad.pbac");
    ASSERT_TRUE(e.has_value()) << text;
    EXPECT_EQ(e->kind(), ErrorKind::kInputData);
    EXPECT_NE(std::string(e->what()).find(text), std::string::npos) << e->what();
  };
  expect(std::vector<char>(bytes.size(), 0), "is not a pbac checkpoint");
  std::vector<char> json(200, ' ');
  std::memcpy(json.data(), "{\"config\": 1}", 13);
  expect(json, "is not a pbac checkpoint");
  // A future and a zero format version, with a header CRC that matches (a real newer file).
  for (uint32_t version : {2u, 0u}) {
    std::vector<char> v = bytes;
    std::memcpy(v.data() + 8, &version, 4);
    const uint32_t crc = static_cast<uint32_t>(::crc32(0, reinterpret_cast<Bytef*>(v.data()), 60));
    std::memcpy(v.data() + 60, &crc, 4);
    expect(v, "has format version " + std::to_string(version) + ", this pbac reads version 1");
  }
}

TEST_F(CheckpointFileTest, AbsurdSizesWithValidCrcsAreRefusedBeforeAllocating) {
  const fs::path path = WriteSample();
  const std::vector<char> bytes = Bytes(path);
  const auto fix_crcs = [](std::vector<char>& v, uint32_t count) {
    const uint32_t table = static_cast<uint32_t>(
        ::crc32(0, reinterpret_cast<Bytef*>(v.data() + 64), 64 * count));
    std::memcpy(v.data() + 32, &table, 4);
    const uint32_t head = static_cast<uint32_t>(::crc32(0, reinterpret_cast<Bytef*>(v.data()), 60));
    std::memcpy(v.data() + 60, &head, 4);
  };
  const auto expect_damaged = [&](std::vector<char> v) {
    fix_crcs(v, 3);
    Store(dir_ / "absurd.pbac", v);
    const std::optional<Error> e = LoadError(dir_ / "absurd.pbac");
    ASSERT_TRUE(e.has_value());
    EXPECT_EQ(e->kind(), ErrorKind::kInputData);
    EXPECT_NE(std::string(e->what()).find("damaged"), std::string::npos) << e->what();
  };
  // Section 0 claims 2^62 bytes.
  std::vector<char> huge = bytes;
  const uint64_t big = 1ull << 62;
  std::memcpy(huge.data() + 64 + 48, &big, 8);
  expect_damaged(huge);
  // The header claims a 2^62-byte file and 2^31 sections.
  std::vector<char> file = bytes;
  std::memcpy(file.data() + 16, &big, 8);
  expect_damaged(file);
  std::vector<char> count = bytes;
  const uint32_t many = 1u << 31;
  std::memcpy(count.data() + 12, &many, 4);
  expect_damaged(count);
  // Overlapping sections: section 1 starts inside section 0.
  std::vector<char> overlap = bytes;
  uint64_t offset = 0;
  std::memcpy(&offset, overlap.data() + 128 + 40, 8);
  offset -= 4;
  std::memcpy(overlap.data() + 128 + 40, &offset, 8);
  expect_damaged(overlap);
  // Trailing bytes after the declared end.
  std::vector<char> longer = bytes;
  longer.push_back('x');
  Store(dir_ / "longer.pbac", longer);
  const std::optional<Error> e = LoadError(dir_ / "longer.pbac");
  ASSERT_TRUE(e.has_value());
  EXPECT_NE(std::string(e->what()).find("1 bytes after its declared end"), std::string::npos);
}

TEST_F(CheckpointFileTest, CommitReplacesAtomicallyAndAFailedWriteKeepsTheOldFile) {
  const fs::path path = WriteSample("ckpt.pbac");
  const std::vector<char> before = Bytes(path);
  // Disk full: RLIMIT_FSIZE makes write() fail with EFBIG (SIGXFSZ ignored) after 1 KB.
  const std::vector<float> big(4096, 1.0f);
  CheckpointWriter w;
  AddArray(w, "critic.params", std::span<const float>(big));
  rlimit old{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old), 0);
  auto* previous = std::signal(SIGXFSZ, SIG_IGN);
  rlimit small = old;
  small.rlim_cur = 1024;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  std::optional<Error> error;
  try {
    w.Commit(path);
  } catch (const Error& e) {
    error = e;
  }
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &old), 0);
  std::signal(SIGXFSZ, previous);
  ASSERT_TRUE(error.has_value());
  EXPECT_EQ(error->kind(), ErrorKind::kIo);
  EXPECT_NE(std::string(error->what()).find("no space left writing " + path.string()), std::string::npos)
      << error->what();
  EXPECT_NE(std::string(error->what()).find("needed about 0.0165 MB"), std::string::npos)
      << error->what();
  EXPECT_EQ(Bytes(path), before);  // the previous checkpoint is intact
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) files += e.is_regular_file();
  EXPECT_EQ(files, 1);  // and no temp file is left
  EXPECT_FALSE(LoadError(path).has_value());
  // With space back, the same commit replaces it.
  w.Commit(path);
  EXPECT_EQ(CheckpointReader::Open(path).Section("critic.params").size, big.size() * 4);
}

TEST_F(CheckpointFileTest, UnwritableFolderIsAnIoError) {
  CheckpointWriter w;
  w.AddCopy("x", {});
  try {
    w.Commit(dir_ / "no" / "such" / "folder" / "c.pbac");
    ADD_FAILURE() << "no throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kIo);
    EXPECT_NE(std::string(e.what()).find("cannot write "), std::string::npos) << e.what();
  }
  try {
    CheckpointReader::Open(dir_ / "missing.pbac");
    ADD_FAILURE() << "no throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kIo);
    EXPECT_NE(std::string(e.what()).find("cannot open checkpoint"), std::string::npos);
  }
}

TEST(Crc32, KnownValue) {
  const std::string text = "123456789";
  EXPECT_EQ(Crc32(std::as_bytes(std::span(text.data(), text.size()))), 0xCBF43926u);
}

}  // namespace
}  // namespace pbac::core
