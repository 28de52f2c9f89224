// modelio/agent_export.h: the safetensors writer/reader and the PBAC export/import.
// - Round trip: export, import into an agent built with another seed: byte-identical actor,
//   critics, target critics and log α, identical evaluation actions.
// - The file parsed independently here (length field, JSON header, raw bytes): names, shapes,
//   contiguous offsets, metadata, values at the documented parameter positions, and a
//   double-precision forward pass of the documented PyTorch topology from the file's tensors
//   that reproduces ActEval (actor) and the critics' Q values (online and target).
// - Every refusal of the reader and of ImportAgent is core::Error(kInputData), one line, naming
//   the file; atomic writes leave no .tmp behind; write failures are kIo.
#include "modelio/agent_export.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <fcntl.h>
#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <zlib.h>
#include <nlohmann/json.hpp>

#include "agents/pbac.h"
#include "agents/registry.h"
#include "core/error.h"
#include "core/settings.h"
#include "core/parallel.h"
#include "core/rng.h"

namespace pbac::modelio {
namespace {

namespace fs = std::filesystem;
using agents::ActorKind;
using agents::Pbac;
using agents::PbacConfig;
using kernels::Activation;

constexpr int kObs = 5;
constexpr int kAct = 2;
constexpr int kK = 3;
constexpr int kBatch = 8;
constexpr int kEvalRows = 4;

// One acting env, kEvalRows evaluation rows, batches of kBatch.
agents::AgentDims SmallDims(uint64_t seed, int obs_dim = kObs, int act_dim = kAct) {
  return {.obs_dim = obs_dim, .act_dim = act_dim, .num_envs = 1, .max_eval_batch = kEvalRows,
          .batch_size = kBatch, .seed = seed};
}

PbacConfig SmallConfig(ActorKind kind) {
  PbacConfig c;
  c.num_critics = kK;
  c.actor_kind = kind;
  c.tau = 0.3;  // targets visibly different from the online critics after a few updates
  c.actor_network = {.hidden_dim = 8, .num_layers = 3, .activation = Activation::kCrelu,
                     .layer_norm = true};
  c.critic_network = {.hidden_dim = 6, .num_layers = 2, .activation = Activation::kRelu,
                      .layer_norm = false};
  if (kind == ActorKind::kDeterministic) c.target_init = agents::TargetInit::kIndependent;
  return c;
}

agents::SampledBatch MakeBatch(uint64_t salt) {
  agents::SampledBatch batch(kBatch, kObs, kAct);
  core::RngStream rng(salt, core::StreamPurpose::kTest, 3);
  for (float& x : batch.obs) x = static_cast<float>(rng.Uniform(-1.5, 1.5));
  for (float& x : batch.action) x = static_cast<float>(rng.Uniform(-0.95, 0.95));
  for (float& x : batch.reward) x = static_cast<float>(rng.Uniform(-1.0, 2.0));
  for (float& x : batch.next_obs) x = static_cast<float>(rng.Uniform(-1.5, 1.5));
  for (int b = 0; b < kBatch; ++b) {
    batch.terminated[b] = b % 4 == 1;
    batch.truncated[b] = 0;
    batch.indices[b] = b;
  }
  return batch;
}

// An agent after a few updates (so targets, α and all parameters moved off their init).
Pbac TrainedAgent(const PbacConfig& config, uint64_t seed, core::ThreadPool& pool) {
  Pbac agent(config, SmallDims(seed));
  const agents::SampledBatch batch = MakeBatch(seed);
  for (int i = 0; i < 3; ++i) agent.Update(pool, batch);
  return agent;
}

bool SameBytes(std::span<const float> a, std::span<const float> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
}

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteBytes(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good());
}

std::string LengthField(uint64_t n) {
  std::string s(8, '\0');
  for (int i = 0; i < 8; ++i) s[i] = static_cast<char>((n >> (8 * i)) & 0xff);
  return s;
}

uint64_t ReadLength(const std::string& bytes) {
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | static_cast<unsigned char>(bytes[i]);
  return n;
}

// The header text without pbac's checksum entries, as another writer would write it.
std::string WithoutChecksums(const std::string& header_text) {
  nlohmann::ordered_json h = nlohmann::ordered_json::parse(header_text);
  nlohmann::ordered_json& meta = h["__metadata__"];
  for (auto it = meta.begin(); it != meta.end();) {
    it = it.key().starts_with("pbac_") ? meta.erase(it) : std::next(it);
  }
  return h.dump();
}

// A file from a header text and raw data, as another writer might produce it.
std::string MakeFile(const std::string& header, const std::string& data) {
  return LengthField(header.size()) + header + data;
}

std::vector<float> Floats(std::span<const float> s) { return {s.begin(), s.end()}; }

class SafetensorsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           (std::string("pbac_safetensors_") + info->name() + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Names of the files in the test folder.
  std::vector<std::string> Listing() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }

  fs::path dir_;
  core::ThreadPool pool_{1};
};

// Runs f, which must throw core::Error of `kind` with a one-line message naming `path` and
// containing `needle`.
void ExpectError(const std::function<void()>& f, core::ErrorKind kind, const fs::path& path,
                 const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no error for " << path << " (expected '" << needle << "')";
  } catch (const core::Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.kind(), kind) << what;
    EXPECT_NE(what.find(path.string()), std::string::npos) << what;
    EXPECT_NE(what.find(needle), std::string::npos) << "expected '" << needle << "' in: " << what;
    EXPECT_EQ(std::count_if(what.begin(), what.end(),
                            [](char c) { return static_cast<unsigned char>(c) < 0x20; }),
              0)
        << what;
  }
}

// Both the reader and ImportAgent refuse the file with kInputData.
void ExpectRefused(const fs::path& path, const std::string& needle, Pbac* agent = nullptr) {
  ExpectError([&] { SafetensorsFile::Read(path); }, core::ErrorKind::kInputData, path, needle);
  if (agent != nullptr) {
    ExpectError([&] { ImportAgent(*agent, path); }, core::ErrorKind::kInputData, path, needle);
  }
}

// ---------------------------------------------------------------------------------------------
// Independent parsing of a file and the documented topology in double precision.

struct RawTensor {
  std::string dtype;
  std::vector<int64_t> shape;
  uint64_t begin = 0, end = 0;
  std::vector<float> values;
};

struct RawFile {
  uint64_t header_length = 0;
  std::string header_text;  // as written, padding included
  nlohmann::json header;
  std::map<std::string, RawTensor> tensors;
  std::map<std::string, std::string> metadata;
};

RawFile ParseIndependently(const fs::path& path) {
  const std::string bytes = ReadBytes(path);
  RawFile f;
  EXPECT_GE(bytes.size(), 8u);
  f.header_length = ReadLength(bytes);
  EXPECT_LE(8 + f.header_length, bytes.size());
  f.header_text = bytes.substr(8, f.header_length);
  f.header = nlohmann::json::parse(f.header_text);
  const size_t data_start = 8 + f.header_length;
  for (const auto& [name, entry] : f.header.items()) {
    if (name == "__metadata__") {
      for (const auto& [k, v] : entry.items()) f.metadata[k] = v.get<std::string>();
      continue;
    }
    RawTensor t;
    t.dtype = entry.at("dtype").get<std::string>();
    t.shape = entry.at("shape").get<std::vector<int64_t>>();
    t.begin = entry.at("data_offsets").at(0).get<uint64_t>();
    t.end = entry.at("data_offsets").at(1).get<uint64_t>();
    EXPECT_LE(data_start + t.end, bytes.size());
    t.values.resize((t.end - t.begin) / 4);
    std::memcpy(t.values.data(), bytes.data() + data_start + t.begin, t.values.size() * 4);
    f.tensors[name] = std::move(t);
  }
  return f;
}

// One network from the file's tensors: Linear -> [LayerNorm] -> act -> ... -> Linear.
std::vector<double> ForwardFromFile(const RawFile& f, const std::string& prefix, int layers,
                                    bool layer_norm, bool crelu, std::vector<double> x) {
  for (int l = 0; l < layers; ++l) {
    const RawTensor& w = f.tensors.at(prefix + "." + std::to_string(l) + ".weight");
    const RawTensor& b = f.tensors.at(prefix + "." + std::to_string(l) + ".bias");
    const int64_t out = w.shape[0], in = w.shape[1];
    EXPECT_EQ(in, static_cast<int64_t>(x.size()));
    std::vector<double> z(out);
    for (int64_t o = 0; o < out; ++o) {
      double acc = b.values[o];
      for (int64_t i = 0; i < in; ++i) acc += double{w.values[o * in + i]} * x[i];
      z[o] = acc;
    }
    if (l == layers - 1) return z;
    if (layer_norm) {
      double mean = 0, var = 0;
      for (double v : z) mean += v;
      mean /= static_cast<double>(out);
      for (double v : z) var += (v - mean) * (v - mean);
      var /= static_cast<double>(out);
      for (double& v : z) v = (v - mean) / std::sqrt(var + 1e-5);
    }
    x.assign(crelu ? 2 * out : out, 0.0);
    for (int64_t o = 0; o < out; ++o) {
      x[o] = std::max(z[o], 0.0);
      if (crelu) x[out + o] = std::max(-z[o], 0.0);
    }
  }
  return x;
}

// The tensor names and shapes the header documents, for this test's small agents.
std::map<std::string, std::vector<int64_t>> DocumentedShapes(const PbacConfig& c) {
  std::map<std::string, std::vector<int64_t>> shapes;
  const auto add = [&](const std::string& prefix, const agents::NetworkConfig& net, int64_t in0,
                       int64_t out_last) {
    const int64_t m = net.activation == Activation::kCrelu ? 2 : 1;
    for (int l = 0; l < net.num_layers; ++l) {
      const int64_t in = l == 0 ? in0 : m * net.hidden_dim;
      const int64_t out = l == net.num_layers - 1 ? out_last : net.hidden_dim;
      shapes[prefix + "." + std::to_string(l) + ".weight"] = {out, in};
      shapes[prefix + "." + std::to_string(l) + ".bias"] = {out};
    }
  };
  const int64_t per_head = c.actor_kind == ActorKind::kSoft ? 2 * kAct : kAct;
  add("actor", c.actor_network, kObs, c.num_critics * per_head);
  for (int k = 0; k < c.num_critics; ++k) {
    add("critic." + std::to_string(k), c.critic_network, kObs + kAct, 1);
    add("critic_target." + std::to_string(k), c.critic_network, kObs + kAct, 1);
  }
  shapes["log_alpha"] = {1};
  return shapes;
}

// ---------------------------------------------------------------------------------------------

TEST_F(SafetensorsTest, RoundTripIsByteIdenticalAndActsTheSame) {
  for (ActorKind kind : {ActorKind::kSoft, ActorKind::kDeterministic}) {
    SCOPED_TRACE(kind == ActorKind::kSoft ? "soft" : "det");
    const PbacConfig config = SmallConfig(kind);
    Pbac source = TrainedAgent(config, 11, pool_);
    source.log_alpha()[0] += 0.125f;  // deterministic heads do not learn α
    const fs::path path = dir_ / "policy.safetensors";
    ExportAgent(source, path, {{"env_id", "test-env"}, {"step", "123"}});
    EXPECT_EQ(Listing(), std::vector<std::string>{"policy.safetensors"});  // no .tmp

    Pbac fresh(config, SmallDims(99));
    ASSERT_FALSE(SameBytes(fresh.actor().params(), source.actor().params()));
    ASSERT_FALSE(SameBytes(fresh.critics().params(), source.critics().params()));
    ASSERT_FALSE(SameBytes(fresh.log_alpha(), source.log_alpha()));
    ImportAgent(fresh, path);
    EXPECT_TRUE(SameBytes(fresh.actor().params(), source.actor().params()));
    EXPECT_TRUE(SameBytes(fresh.critics().params(), source.critics().params()));
    EXPECT_TRUE(SameBytes(fresh.critics().target_params(), source.critics().target_params()));
    EXPECT_FALSE(SameBytes(source.critics().params(), source.critics().target_params()));
    EXPECT_TRUE(SameBytes(fresh.log_alpha(), source.log_alpha()));

    // The default evaluation action (mean of head means) is deterministic: same actions.
    std::vector<float> obs(kEvalRows * kObs);
    core::RngStream rng(5, core::StreamPurpose::kTest, 0);
    for (float& x : obs) x = static_cast<float>(rng.Uniform(-2.0, 2.0));
    std::vector<float> a(kEvalRows * kAct), b(kEvalRows * kAct);
    source.ActEval(pool_, {obs.data(), kEvalRows, kObs}, {a.data(), kEvalRows, kAct});
    fresh.ActEval(pool_, {obs.data(), kEvalRows, kObs}, {b.data(), kEvalRows, kAct});
    EXPECT_TRUE(SameBytes(a, b));

    // The caller's metadata is kept; re-export over the existing file works, atomically.
    const SafetensorsFile file = SafetensorsFile::Read(path);
    EXPECT_EQ(file.metadata().at("env_id"), "test-env");
    EXPECT_EQ(file.metadata().at("step"), "123");
    ExportAgent(fresh, path);
    EXPECT_EQ(Listing(), std::vector<std::string>{"policy.safetensors"});
    EXPECT_EQ(SafetensorsFile::Read(path).metadata().count("env_id"), 0u);
  }
}

TEST_F(SafetensorsTest, FileLayoutParsedIndependently) {
  for (ActorKind kind : {ActorKind::kSoft, ActorKind::kDeterministic}) {
    SCOPED_TRACE(kind == ActorKind::kSoft ? "soft" : "det");
    const PbacConfig config = SmallConfig(kind);
    Pbac agent = TrainedAgent(config, 23, pool_);
    const fs::path path = dir_ / "agent.safetensors";
    ExportAgent(agent, path);
    const RawFile f = ParseIndependently(path);
    const uint64_t file_size = fs::file_size(path);

    EXPECT_EQ((8 + f.header_length) % 8, 0u);  // data section 8-byte aligned
    const std::map<std::string, std::string> expected_metadata = {
        {"format_version", "pbac-safetensors-1"},
        {"algorithm", "pbac"},
        {"obs_dim", "5"},
        {"act_dim", "2"},
        {"num_critics", "3"},
        {"actor_kind", kind == ActorKind::kSoft ? "soft" : "det"},
        {"actor_hidden_dim", "8"},
        {"actor_num_layers", "3"},
        {"actor_activation", "crelu"},
        {"actor_layer_norm", "true"},
        {"critic_hidden_dim", "6"},
        {"critic_num_layers", "2"},
        {"critic_activation", "relu"},
        {"critic_layer_norm", "false"},
        {"eval_action", "mean_of_head_means"}};
    // The checksums, recomputed with zlib: every tensor's bytes, and the header text with the
    // header checksum's own digits read as zeros.
    std::map<std::string, std::string> metadata = f.metadata;
    for (const auto& [name, t] : f.tensors) {
      const auto it = metadata.find("pbac_crc32." + name);
      ASSERT_NE(it, metadata.end()) << name;
      const uLong crc = crc32(0L, reinterpret_cast<const Bytef*>(t.values.data()),
                              static_cast<uInt>(t.values.size() * sizeof(float)));
      EXPECT_EQ(it->second, fmt::format("{:08x}", crc)) << name;
      metadata.erase(it);
    }
    const std::string header_crc = metadata.at("pbac_header_crc32");
    metadata.erase("pbac_header_crc32");
    std::string zeroed = f.header_text;
    zeroed.replace(zeroed.find(header_crc), 8, "00000000");
    EXPECT_EQ(header_crc, fmt::format("{:08x}", crc32(0L, reinterpret_cast<const Bytef*>(zeroed.data()),
                                                       static_cast<uInt>(zeroed.size()))));
    EXPECT_EQ(metadata, expected_metadata);
    EXPECT_EQ(SafetensorsFile::Read(path).metadata(), expected_metadata);  // checksums kept apart
    EXPECT_TRUE(SafetensorsFile::Read(path).checksummed());

    // Names and shapes as documented; F32; contiguous offsets covering the data section.
    const auto shapes = DocumentedShapes(config);
    ASSERT_EQ(f.tensors.size(), shapes.size());
    std::vector<std::pair<uint64_t, uint64_t>> ranges;
    for (const auto& [name, shape] : shapes) {
      SCOPED_TRACE(name);
      ASSERT_EQ(f.tensors.count(name), 1u);
      const RawTensor& t = f.tensors.at(name);
      EXPECT_EQ(t.dtype, "F32");
      EXPECT_EQ(t.shape, shape);
      int64_t count = 1;
      for (int64_t d : shape) count *= d;
      EXPECT_EQ(t.end - t.begin, static_cast<uint64_t>(count) * 4);
      ranges.emplace_back(t.begin, t.end);
    }
    std::sort(ranges.begin(), ranges.end());
    uint64_t pos = 0;
    for (const auto& [begin, end] : ranges) {
      EXPECT_EQ(begin, pos);
      pos = end;
    }
    EXPECT_EQ(8 + f.header_length + pos, file_size);

    // Values at the documented layout positions.
    const kernels::EnsembleMlpShape as = agent.actor().mlp().shape();
    const std::span<const float> ap = std::as_const(agent).actor().params();
    for (int l = 0; l < as.num_layers; ++l) {
      const RawTensor& w = f.tensors.at("actor." + std::to_string(l) + ".weight");
      const RawTensor& b = f.tensors.at("actor." + std::to_string(l) + ".bias");
      const int in = as.LayerInDim(l), out = as.LayerOutDim(l);
      for (int i : {0, out / 2, out - 1}) {
        for (int j : {0, in / 3, in - 1}) {
          EXPECT_EQ(w.values[size_t(i) * in + j], ap[as.WeightOffset(l, 0) + int64_t{i} * in + j]);
        }
        EXPECT_EQ(b.values[i], ap[as.BiasOffset(l, 0) + i]);
      }
    }
    EXPECT_TRUE(SameBytes(f.tensors.at("actor.0.weight").values,
                          ap.subspan(as.WeightOffset(0, 0), size_t(as.LayerOutDim(0)) * kObs)));
    const kernels::EnsembleMlpShape cs = agent.critics().mlp().shape();
    for (const char* prefix : {"critic", "critic_target"}) {
      const std::span<const float> cp = std::string(prefix) == "critic"
                                            ? std::as_const(agent).critics().params()
                                            : std::as_const(agent).critics().target_params();
      for (int k = 0; k < kK; ++k) {
        for (int l = 0; l < cs.num_layers; ++l) {
          const std::string name = std::string(prefix) + "." + std::to_string(k) + "." +
                                   std::to_string(l);
          const RawTensor& w = f.tensors.at(name + ".weight");
          const RawTensor& b = f.tensors.at(name + ".bias");
          const int in = cs.LayerInDim(l), out = cs.LayerOutDim(l);
          EXPECT_TRUE(SameBytes(w.values, cp.subspan(cs.WeightOffset(l, k), size_t(out) * in)))
              << name;
          EXPECT_TRUE(SameBytes(b.values, cp.subspan(cs.BiasOffset(l, k), out))) << name;
          EXPECT_EQ(w.values[size_t(out - 1) * in + 1],
                    cp[cs.WeightOffset(l, k) + int64_t{out - 1} * in + 1]);
        }
      }
    }
    EXPECT_EQ(f.tensors.at("log_alpha").values[0], agent.log_alpha()[0]);

    // The documented topology, evaluated from the file, reproduces the agent.
    // Actor: ActEval (mean of head means) from units h·2A + j (μ) resp. h·A + j.
    std::vector<float> obs(kEvalRows * kObs);
    core::RngStream rng(8, core::StreamPurpose::kTest, 1);
    for (float& x : obs) x = static_cast<float>(rng.Uniform(-2.0, 2.0));
    std::vector<float> actions(kEvalRows * kAct);
    agent.ActEval(pool_, {obs.data(), kEvalRows, kObs}, {actions.data(), kEvalRows, kAct});
    for (int r = 0; r < kEvalRows; ++r) {
      const std::vector<double> out =
          ForwardFromFile(f, "actor", 3, true, true,
                          std::vector<double>(obs.begin() + r * kObs, obs.begin() + (r + 1) * kObs));
      for (int j = 0; j < kAct; ++j) {
        double sum = 0;
        for (int h = 0; h < kK; ++h) {
          sum += kind == ActorKind::kSoft ? std::tanh(out[h * 2 * kAct + j])
                                          : std::clamp(std::tanh(out[h * kAct + j]), -0.9999, 0.9999);
        }
        EXPECT_NEAR(actions[r * kAct + j], sum / kK, 1e-5) << "row " << r << " action " << j;
      }
    }
    // Critics: Q_k(concat(obs, action)) for the online and the target networks.
    const agents::SampledBatch batch = MakeBatch(77);
    std::vector<float> q(kK * kBatch), q_target(kK * kBatch);
    agent.critics().ForwardForLoss(pool_, batch.obs_view(), batch.action_view(), q.data());
    agent.critics().TargetQ(pool_, batch.obs_view(), batch.action_view(), q_target.data());
    for (int k = 0; k < kK; ++k) {
      for (int b = 0; b < kBatch; ++b) {
        std::vector<double> x(batch.obs.begin() + b * kObs, batch.obs.begin() + (b + 1) * kObs);
        x.insert(x.end(), batch.action.begin() + b * kAct, batch.action.begin() + (b + 1) * kAct);
        const double qk = ForwardFromFile(f, "critic." + std::to_string(k), 2, false, false, x)[0];
        const double qt =
            ForwardFromFile(f, "critic_target." + std::to_string(k), 2, false, false, x)[0];
        EXPECT_NEAR(q[k * kBatch + b], qk, 1e-5 * (1 + std::abs(qk)));
        EXPECT_NEAR(q_target[k * kBatch + b], qt, 1e-5 * (1 + std::abs(qt)));
      }
    }
  }
}

TEST_F(SafetensorsTest, GenericWriterAndReader) {
  const std::vector<float> m = {1, 2, 3, 4, 5, 6};
  const std::vector<float> s = {-7.5f};
  const std::vector<SafetensorsF32> tensors = {
      {"matrix", {2, 3}, m}, {"empty", {0, 4}, {}}, {"scalar", {}, s}};
  const fs::path path = dir_ / "generic.safetensors";
  WriteSafetensors(path, tensors, {{"k", "v"}});
  const SafetensorsFile f = SafetensorsFile::Read(path);
  EXPECT_EQ(f.names(), (std::vector<std::string>{"matrix", "empty", "scalar"}));
  EXPECT_EQ(f.metadata(), (SafetensorsMetadata{{"k", "v"}}));
  std::vector<float> out(6), one(1);
  const std::vector<int64_t> shape23 = {2, 3}, shape_scalar = {};
  f.ReadF32("matrix", shape23, out);
  EXPECT_EQ(out, m);
  f.ReadF32("scalar", shape_scalar, one);
  EXPECT_EQ(one, s);
  ASSERT_NE(f.Find("empty"), nullptr);
  EXPECT_EQ(f.Find("empty")->shape, (std::vector<int64_t>{0, 4}));
  EXPECT_EQ(f.Find("nope"), nullptr);
  const std::vector<int64_t> shape32 = {3, 2};
  ExpectError([&] { f.ReadF32("matrix", shape32, out); }, core::ErrorKind::kInputData, path,
              "tensor 'matrix' has shape [2, 3], expected [3, 2]");
  ExpectError([&] { f.ReadF32("absent", shape23, out); }, core::ErrorKind::kInputData, path,
              "missing tensor 'absent'");

  EXPECT_TRUE(f.checksummed());

  // No tensors, no metadata: only the header checksum, padded to 8 bytes.
  WriteSafetensors(dir_ / "none.safetensors", {});
  const std::string bytes = ReadBytes(dir_ / "none.safetensors");
  ASSERT_EQ(bytes.size(), 8 + ReadLength(bytes));
  EXPECT_EQ(ReadLength(bytes) % 8, 0u);
  EXPECT_TRUE(bytes.substr(8).starts_with(R"({"__metadata__":{"pbac_header_crc32":")")) << bytes;
  const SafetensorsFile none = SafetensorsFile::Read(dir_ / "none.safetensors");
  EXPECT_TRUE(none.names().empty());
  EXPECT_TRUE(none.metadata().empty());
  EXPECT_TRUE(none.checksummed());

  // Files from another writer: header order unrelated to data order, trailing spaces.
  const fs::path other = dir_ / "other.safetensors";
  float data[3] = {1.5f, 2.5f, 3.5f};
  WriteBytes(other, MakeFile(R"({"b":{"dtype":"F32","shape":[1],"data_offsets":[8,12]},)"
                             R"("a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}}   )",
                             std::string(reinterpret_cast<const char*>(data), sizeof(data))));
  const SafetensorsFile o = SafetensorsFile::Read(other);
  EXPECT_FALSE(o.checksummed());  // another writer's file: read, but nothing to verify
  EXPECT_EQ(o.names(), (std::vector<std::string>{"a", "b"}));
  std::vector<float> b1(1);
  const std::vector<int64_t> shape1 = {1};
  o.ReadF32("b", shape1, b1);
  EXPECT_EQ(b1[0], 3.5f);
}

TEST_F(SafetensorsTest, ReaderRefusesMalformedFiles) {
  Pbac agent(SmallConfig(ActorKind::kSoft), SmallDims(3));
  const fs::path good = dir_ / "good.safetensors";
  ExportAgent(agent, good);
  const std::string bytes = ReadBytes(good);
  const uint64_t n = ReadLength(bytes);
  const fs::path bad = dir_ / "bad.safetensors";

  ExpectRefused(dir_ / "missing.safetensors", "cannot open", &agent);
  ExpectRefused(dir_, "not a regular file", &agent);

  // Truncated at several offsets.
  for (size_t cut : {size_t{0}, size_t{1}, size_t{7}}) {
    WriteBytes(bad, bytes.substr(0, cut));
    ExpectRefused(bad, "shorter than the 8-byte", &agent);
  }
  for (size_t cut : {size_t{8}, size_t{9}, size_t(8 + n / 2), size_t(8 + n - 1)}) {
    WriteBytes(bad, bytes.substr(0, cut));
    ExpectRefused(bad, "exceeds the", &agent);
  }
  for (size_t cut : {size_t(8 + n), size_t(8 + n + 3), bytes.size() - 4, bytes.size() - 1}) {
    WriteBytes(bad, bytes.substr(0, cut));
    ExpectRefused(bad, "lie outside the", &agent);
  }
  // Header lengths far beyond the file (refused before allocating).
  for (uint64_t huge : {~uint64_t{0}, uint64_t{1} << 40, uint64_t{bytes.size()}}) {
    WriteBytes(bad, LengthField(huge) + bytes.substr(8));
    ExpectRefused(bad, "exceeds the", &agent);
  }

  // Bad JSON.
  const std::string t = R"("x":{"dtype":"F32","shape":[1],"data_offsets":[0,4]})";
  const std::string four(4, '\0');
  for (const auto& [header, needle] : std::vector<std::pair<std::string, std::string>>{
           {"", "does not start with '{'"},
           {"[1, 2]", "does not start with '{'"},
           {"{\"x\": ", "not valid JSON"},
           {"{" + t + ",}", "not valid JSON"},
           {"{" + t + "} trailing", "not valid JSON"},
           {"{\"\xff\xfe\": 1}", "not valid JSON"},
           {"{\"a\\nb\": [1]}", "tensor 'a\\x0ab': entry is not a JSON object"},
           {"{\"\xc3\xa9\": [1]}", "tensor '\xc3\xa9': entry is not a JSON object"},
           {"{" + t + "," + t + "}", "repeats the key 'x'"},
           {R"({"x": [1]})", "entry is not a JSON object"},
           {R"({"x":{"dtype":"F32","shape":[1],"data_offsets":[0,4],"extra":1}})",
            "unknown field 'extra'"},
           {R"({"x":{"shape":[1],"data_offsets":[0,4]}})", "dtype missing"},
           {R"({"x":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", "integers >= 0"},
           {R"({"x":{"dtype":"F32","shape":[1.0],"data_offsets":[0,4]}})", "integers >= 0"},
           {R"({"x":{"dtype":"F32","shape":[1],"data_offsets":[0]}})", "data_offsets missing"},
           {R"({"x":{"dtype":"F32","shape":[1],"data_offsets":[4,0]}})", "end before"},
           {R"({"x":{"dtype":"F32","shape":[4294967296,4294967296,16],"data_offsets":[0,4]}})",
            "too large"},
           {R"({"x":{"dtype":"F32","shape":[4294967296,4294967296,0],"data_offsets":[0,4]}})",
            "hold 4 bytes, but F32 [4294967296, 4294967296, 0] needs 0"},
           {R"({"x":{"dtype":"F64","shape":[2305843009213693952],"data_offsets":[0,4]}})",
            "too large"},
           {R"({"__metadata__":{"a":1},)" + t + "}", "value of 'a' is not a string"},
           {R"({"__metadata__":[],)" + t + "}", "__metadata__ is not a JSON object"},
       }) {
    SCOPED_TRACE(header);
    WriteBytes(bad, MakeFile(header, four));
    ExpectRefused(bad, needle, &agent);
  }

  // dtypes: unknown names are refused by the reader; a known non-F32 dtype by the typed read.
  WriteBytes(bad, MakeFile(R"({"x":{"dtype":"F99","shape":[1],"data_offsets":[0,4]}})", four));
  ExpectRefused(bad, "unknown dtype \"F99\"");
  WriteBytes(bad, MakeFile(R"({"x":{"dtype":"f32","shape":[1],"data_offsets":[0,4]}})", four));
  ExpectRefused(bad, "unknown dtype \"f32\"");
  {
    std::string h = bytes.substr(8, n);
    const size_t p = h.find(R"("actor.0.weight":{"dtype":"F32")");
    ASSERT_NE(p, std::string::npos);
    h.replace(h.find("F32", p), 3, "I32");  // same size: structurally valid, wrong type
    WriteBytes(bad, LengthField(n) + h + bytes.substr(8 + n));
    ExpectRefused(bad, "header checksum mismatch", &agent);  // the edit is damage to the header
    // The same edit in a file without checksums (another writer's) reaches the typed read.
    h = WithoutChecksums(h);
    WriteBytes(bad, LengthField(h.size()) + h + bytes.substr(8 + n));
    EXPECT_NO_THROW(SafetensorsFile::Read(bad));
    ExpectError([&] { ImportAgent(agent, bad); }, core::ErrorKind::kInputData, bad,
                "tensor 'actor.0.weight' has dtype I32, expected F32");
    h.replace(h.find("I32"), 3, "F16");  // half the bytes the offsets hold
    WriteBytes(bad, LengthField(h.size()) + h + bytes.substr(8 + n));
    ExpectRefused(bad, "but F16", &agent);
  }

  // Offsets: overlap, gap, trailing bytes, size mismatch, out of range.
  const std::string a8 = R"("a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]})";
  for (const auto& [header, data_size, needle] :
       std::vector<std::tuple<std::string, size_t, std::string>>{
           {"{" + a8 + R"(,"b":{"dtype":"F32","shape":[2],"data_offsets":[4,12]}})", 12,
            "tensors 'a' and 'b' overlap"},
           {"{" + a8 + R"(,"b":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", 8,
            "overlap"},
           {"{" + a8 + R"(,"b":{"dtype":"F32","shape":[2],"data_offsets":[12,20]}})", 20,
            "4 unused bytes before tensor 'b'"},
           {R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[4,12]}})", 12,
            "4 unused bytes before tensor 'a'"},
           {"{" + a8 + "}", 12, "4 bytes at the end of the data section belong to no tensor"},
           {R"({"a":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", 8,
            "hold 8 bytes, but F32 [3] needs 12"},
           {R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", 4, "lie outside"},
       }) {
    SCOPED_TRACE(header);
    WriteBytes(bad, MakeFile(header, std::string(data_size, '\0')));
    ExpectRefused(bad, needle, &agent);
  }
}

// Rewrites an export with `edit` applied to its tensor list and metadata.
void RewriteExport(const fs::path& from, const fs::path& to,
                   const std::function<void(std::vector<SafetensorsF32>&, SafetensorsMetadata&,
                                            std::vector<std::vector<float>>&)>& edit) {
  const SafetensorsFile f = SafetensorsFile::Read(from);
  std::vector<std::vector<float>> storage;
  storage.reserve(f.names().size() + 4);
  std::vector<SafetensorsF32> tensors;
  for (const std::string& name : f.names()) {
    const SafetensorsTensorInfo& info = *f.Find(name);
    storage.emplace_back((info.end - info.begin) / 4);
    f.ReadF32(name, info.shape, storage.back());
    tensors.push_back({name, info.shape, storage.back()});
  }
  SafetensorsMetadata meta = f.metadata();
  edit(tensors, meta, storage);
  WriteSafetensors(to, tensors, meta);
}

TEST_F(SafetensorsTest, ImportRefusesOtherShapesAndTensorSets) {
  const PbacConfig config = SmallConfig(ActorKind::kSoft);
  Pbac source = TrainedAgent(config, 5, pool_);
  const fs::path good = dir_ / "good.safetensors";
  ExportAgent(source, good);
  const fs::path bad = dir_ / "bad.safetensors";
  Pbac target(config, SmallDims(6));
  const std::vector<float> actor0 = Floats(target.actor().params());
  const std::vector<float> critic0 = Floats(target.critics().params());
  const std::vector<float> target0 = Floats(target.critics().target_params());
  const std::vector<float> alpha0 = Floats(target.log_alpha());
  const auto expect_unchanged = [&] {
    EXPECT_TRUE(SameBytes(target.actor().params(), actor0));
    EXPECT_TRUE(SameBytes(target.critics().params(), critic0));
    EXPECT_TRUE(SameBytes(target.critics().target_params(), target0));
    EXPECT_TRUE(SameBytes(target.log_alpha(), alpha0));
  };
  const auto refused = [&](const std::string& needle) {
    ExpectError([&] { ImportAgent(target, bad); }, core::ErrorKind::kInputData, bad, needle);
    expect_unchanged();
  };

  // Missing tensor (late in data order: everything before it would load).
  RewriteExport(good, bad, [](auto& t, auto&, auto&) {
    t.erase(std::find_if(t.begin(), t.end(), [](auto& x) { return x.name == "critic_target.2.1.bias"; }));
  });
  refused("missing tensor 'critic_target.2.1.bias'");
  RewriteExport(good, bad, [](auto& t, auto&, auto&) {
    t.erase(std::find_if(t.begin(), t.end(), [](auto& x) { return x.name == "log_alpha"; }));
  });
  refused("missing tensor 'log_alpha'");
  // Unexpected extra tensor.
  RewriteExport(good, bad, [](auto& t, auto&, auto& storage) {
    storage.push_back({1.0f});
    t.push_back({"actor.3.weight", {1}, storage.back()});
  });
  refused("unexpected tensor 'actor.3.weight'");
  // Shape mismatch with the same element count (transposed), late in the file: the agent must
  // stay untouched although the tensors before it were accepted.
  RewriteExport(good, bad, [](auto& t, auto&, auto&) {
    auto it = std::find_if(t.begin(), t.end(), [](auto& x) { return x.name == "critic_target.2.1.weight"; });
    std::swap(it->shape[0], it->shape[1]);
  });
  refused("tensor 'critic_target.2.1.weight' has shape [6, 1], expected [1, 6]");
  RewriteExport(good, bad, [](auto& t, auto&, auto&) {
    auto it = std::find_if(t.begin(), t.end(), [](auto& x) { return x.name == "actor.1.weight"; });
    it->shape = {it->shape[0] * it->shape[1]};
  });
  refused("tensor 'actor.1.weight' has shape [128], expected [8, 16]");
  // Metadata: not a pbac file, another version, other dimensions.
  RewriteExport(good, bad, [](auto&, auto& m, auto&) { m.erase("format_version"); });
  refused("not a pbac export");
  RewriteExport(good, bad, [](auto&, auto& m, auto&) { m["format_version"] = "pbac-safetensors-2"; });
  refused("format_version is \"pbac-safetensors-2\"");
  RewriteExport(good, bad, [](auto&, auto& m, auto&) { m.erase("critic_layer_norm"); });
  refused("metadata has no critic_layer_norm");
  // eval_action is informational: another value still loads.
  RewriteExport(good, bad, [](auto&, auto& m, auto&) { m["eval_action"] = "mean_of_head_eval_actions"; });
  {
    Pbac other(config, SmallDims(6));
    EXPECT_NO_THROW(ImportAgent(other, bad));
    EXPECT_TRUE(SameBytes(other.actor().params(), source.actor().params()));
  }

  // Agents built with other dimensions or networks.
  const auto refused_by = [&](const PbacConfig& c, int obs_dim, int act_dim,
                              const std::string& needle) {
    Pbac other(c, SmallDims(6, obs_dim, act_dim));
    const std::vector<float> before = Floats(other.actor().params());
    ExpectError([&] { ImportAgent(other, good); }, core::ErrorKind::kInputData, good, needle);
    EXPECT_TRUE(SameBytes(other.actor().params(), before));
  };
  refused_by(config, kObs + 1, kAct, "metadata obs_dim is \"5\", but the agent has \"6\"");
  refused_by(config, kObs, kAct + 1, "metadata act_dim is \"2\", but the agent has \"3\"");
  PbacConfig c = config;
  c.num_critics = 4;
  refused_by(c, kObs, kAct, "metadata num_critics is \"3\", but the agent has \"4\"");
  c = config;
  c.actor_kind = ActorKind::kDeterministic;
  refused_by(c, kObs, kAct, "metadata actor_kind is \"soft\", but the agent has \"det\"");
  c = config;
  c.actor_network.hidden_dim = 9;
  refused_by(c, kObs, kAct, "metadata actor_hidden_dim is \"8\", but the agent has \"9\"");
  c = config;
  c.critic_network.num_layers = 3;
  refused_by(c, kObs, kAct, "metadata critic_num_layers is \"2\", but the agent has \"3\"");
  c = config;
  c.actor_network.activation = Activation::kRelu;
  refused_by(c, kObs, kAct, "metadata actor_activation is \"crelu\", but the agent has \"relu\"");
  c = config;
  c.critic_network.layer_norm = true;
  refused_by(c, kObs, kAct, "metadata critic_layer_norm is \"false\", but the agent has \"true\"");

  // Metadata that lies about a dimension the tensors contradict: the shapes still decide.
  c = config;
  c.actor_network.hidden_dim = 9;
  Pbac wider(c, SmallDims(6));
  RewriteExport(good, bad, [](auto&, auto& m, auto&) { m["actor_hidden_dim"] = "9"; });
  ExpectError([&] { ImportAgent(wider, bad); }, core::ErrorKind::kInputData, bad,
              "tensor 'actor.0.weight' has shape [8, 5], expected [9, 5]");
}

// Every single flipped bit of a small export, anywhere (length field, header, padding, data), is
// refused by ImportAgent as damaged input, and the agent keeps its weights.
TEST_F(SafetensorsTest, EveryFlippedBitIsRefused) {
  Pbac source = TrainedAgent(SmallConfig(ActorKind::kSoft), 41, pool_);
  const fs::path good = dir_ / "good.safetensors";
  ExportAgent(source, good, {{"env_id", "test"}});
  const std::string bytes = ReadBytes(good);
  Pbac target(SmallConfig(ActorKind::kSoft), SmallDims(5));
  const std::vector<float> before = Floats(target.actor().params());
  const fs::path bad = dir_ / "flipped.safetensors";
  WriteBytes(bad, bytes);
  const int fd = ::open(bad.c_str(), O_WRONLY);
  ASSERT_GE(fd, 0);
  int accepted = 0, other_kind = 0;
  std::string first_accepted;
  for (size_t byte = 0; byte < bytes.size(); ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      const char flipped = static_cast<char>(bytes[byte] ^ (1 << bit));
      ASSERT_EQ(::pwrite(fd, &flipped, 1, static_cast<off_t>(byte)), 1);
      try {
        ImportAgent(target, bad);
        if (accepted++ == 0) first_accepted = fmt::format("byte {} bit {}", byte, bit);
      } catch (const core::Error& e) {
        other_kind += e.kind() != core::ErrorKind::kInputData;
      }
    }
    ASSERT_EQ(::pwrite(fd, &bytes[byte], 1, static_cast<off_t>(byte)), 1);
  }
  ::close(fd);
  EXPECT_EQ(accepted, 0) << "of " << bytes.size() * 8 << " flips, first accepted: " << first_accepted;
  EXPECT_EQ(other_kind, 0);
  EXPECT_TRUE(SameBytes(target.actor().params(), before));
  // The names of what was damaged: a data byte names its tensor, a header byte the header.
  std::string flipped = bytes;
  flipped[bytes.size() - 1] = static_cast<char>(flipped[bytes.size() - 1] ^ 1);
  WriteBytes(bad, flipped);
  ExpectRefused(bad, "tensor 'log_alpha': checksum mismatch");
  flipped = bytes;
  const size_t env = bytes.find("\"test\"");
  flipped[env + 1] = 'b';
  WriteBytes(bad, flipped);
  ExpectRefused(bad, "header checksum mismatch");
}

TEST_F(SafetensorsTest, NonFiniteWeightsAreRefusedNamingTensorAndElement) {
  for (float value : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                      -std::numeric_limits<float>::infinity()}) {
    Pbac source(SmallConfig(ActorKind::kSoft), SmallDims(7));
    source.actor().params()[kObs * 3 + 1] = value;  // actor.0.weight, row 3, column 1
    const fs::path path = dir_ / "nonfinite.safetensors";
    ExportAgent(source, path);  // the checksums hold: the file is intact, its weights are not
    Pbac target(SmallConfig(ActorKind::kSoft), SmallDims(8));
    const std::vector<float> before = Floats(target.actor().params());
    const std::string text = std::isnan(value) ? "nan" : (value > 0 ? "inf" : "-inf");
    ExpectError([&] { ImportAgent(target, path); }, core::ErrorKind::kNumerical, path,
                fmt::format("tensor 'actor.0.weight' holds {} at element {} (row 3, column 1)", text,
                            kObs * 3 + 1));
    EXPECT_TRUE(SameBytes(target.actor().params(), before));
  }
}

TEST_F(SafetensorsTest, FilesWithoutChecksumsStillLoadAndChecksumKeysAreReserved) {
  Pbac source = TrainedAgent(SmallConfig(ActorKind::kSoft), 13, pool_);
  const fs::path path = dir_ / "agent.safetensors";
  ExportAgent(source, path);
  const std::string bytes = ReadBytes(path);
  const uint64_t n = ReadLength(bytes);
  const std::string h = WithoutChecksums(bytes.substr(8, n));
  const fs::path old = dir_ / "old.safetensors";
  WriteBytes(old, LengthField(h.size()) + h + bytes.substr(8 + n));
  EXPECT_FALSE(SafetensorsFile::Read(old).checksummed());
  Pbac target(SmallConfig(ActorKind::kSoft), SmallDims(9));
  ImportAgent(target, old);
  EXPECT_TRUE(SameBytes(target.actor().params(), source.actor().params()));
  for (const char* key : {"pbac_crc32.actor.0.weight", "pbac_header_crc32"}) {
    ExpectError([&] { ExportAgent(source, dir_ / "x.safetensors", {{key, "0"}}); },
                core::ErrorKind::kUsage, dir_ / "x.safetensors", "reserved for checksums");
  }
}

TEST_F(SafetensorsTest, WritesAreAtomicAndFailuresAreIoErrors) {
  Pbac agent(SmallConfig(ActorKind::kSoft), SmallDims(3));
  // Into a folder that does not exist: kIo naming the file, nothing created.
  const fs::path nowhere = dir_ / "no" / "such" / "policy.safetensors";
  ExpectError([&] { ExportAgent(agent, nowhere); }, core::ErrorKind::kIo, nowhere.string() + ".tmp",
              "cannot create");
  EXPECT_TRUE(Listing().empty());
  // Over an existing folder: the rename fails, the .tmp is removed.
  const fs::path folder = dir_ / "folder.safetensors";
  fs::create_directories(folder / "child");
  ExpectError([&] { ExportAgent(agent, folder); }, core::ErrorKind::kIo, folder, "cannot rename");
  EXPECT_EQ(Listing(), std::vector<std::string>{"folder.safetensors"});
  // A stale .tmp from a crashed writer is replaced, and the final file is complete.
  const fs::path path = dir_ / "policy.safetensors";
  WriteBytes(fs::path(path.string() + ".tmp"), "garbage");
  ExportAgent(agent, path);
  EXPECT_EQ(Listing(), (std::vector<std::string>{"folder.safetensors", "policy.safetensors"}));
  EXPECT_NO_THROW(ImportAgent(agent, path));
  // Reserved metadata keys are the caller's mistake.
  ExpectError([&] { ExportAgent(agent, path, {{"obs_dim", "3"}}); }, core::ErrorKind::kUsage, path,
              "metadata key 'obs_dim' is reserved");
  // Write failures (a full disk) are kIo naming the file.
  if (fs::exists("/dev/full")) {
    const std::vector<float> v(1024, 1.0f);
    const std::vector<SafetensorsF32> tensors = {{"v", {1024}, v}};
    // /dev/full cannot be renamed over, but the write fails first: it is the .tmp that is
    // written, so point a symlink at /dev/full to exercise the checked write.
    const fs::path full = dir_ / "full.safetensors";
    fs::create_symlink("/dev/full", full.string() + ".tmp");
    ExpectError([&] { WriteSafetensors(full, tensors); }, core::ErrorKind::kIo, full,
                "cannot ");
  }
}

// Every registered algorithm: export after a few updates, import into an agent of another seed,
// and the import acts exactly as the exporter (ActEval, deterministic for every default
// evaluation action) and re-exports the same bytes; another algorithm's file is refused naming
// the algorithm.
std::unique_ptr<agents::AgentConfig> SmallAlgorithm(const std::string& name) {
  std::unique_ptr<agents::AgentConfig> config = agents::MakeAgentConfig(name);
  core::Settings settings;
  config->Register(settings);
  std::vector<std::string> flags;
  for (const std::string& key : settings.Keys()) {
    if (key.ends_with("_hidden_dim")) flags.push_back("--" + key + "=8");
  }
  settings.ApplyFlags(flags);
  return config;
}

TEST_F(SafetensorsTest, EveryAlgorithmRoundTrips) {
  const std::vector<float> obs = [] {
    std::vector<float> x(kEvalRows * kObs);
    core::RngStream rng(3, core::StreamPurpose::kTest, 1);
    for (float& v : x) v = static_cast<float>(rng.Uniform(-1, 1));
    return x;
  }();
  for (const std::string& name : agents::AlgorithmNames()) {
    SCOPED_TRACE(name);
    const std::unique_ptr<agents::AgentConfig> config = SmallAlgorithm(name);
    const agents::AgentDims dims{.obs_dim = kObs, .act_dim = kAct, .num_envs = 1,
                                 .max_eval_batch = kEvalRows, .batch_size = kBatch, .seed = 11};
    std::unique_ptr<agents::Agent> source = config->Make(dims);
    agents::SampledBatch batch(kBatch, kObs, kAct, source->insertion_mask_width());
    core::RngStream rng(4, core::StreamPurpose::kTest, 2);
    for (float& v : batch.obs) v = static_cast<float>(rng.Uniform(-1, 1));
    for (float& v : batch.next_obs) v = static_cast<float>(rng.Uniform(-1, 1));
    for (float& v : batch.action) v = static_cast<float>(rng.Uniform(-1, 1));
    for (float& v : batch.reward) v = static_cast<float>(rng.Uniform(-1, 1));
    for (auto& m : batch.masks) m = 1;
    for (int u = 0; u < 3; ++u) source->Update(pool_, batch);
    const fs::path path = dir_ / (name + ".safetensors");
    ExportAgent(*source, path, {{"env_id", "test"}});
    EXPECT_EQ(SafetensorsFile::Read(path).metadata().at("algorithm"), name);

    agents::AgentDims other = dims;
    other.seed = 12;
    std::unique_ptr<agents::Agent> fresh = config->Make(other);
    std::vector<float> a(kEvalRows * kAct), b(kEvalRows * kAct);
    source->ActEval(pool_, {obs.data(), kEvalRows, kObs}, {a.data(), kEvalRows, kAct});
    fresh->ActEval(pool_, {obs.data(), kEvalRows, kObs}, {b.data(), kEvalRows, kAct});
    EXPECT_FALSE(SameBytes(a, b)) << "another seed acts the same before the import";
    ImportAgent(*fresh, path);
    fresh->ActEval(pool_, {obs.data(), kEvalRows, kObs}, {b.data(), kEvalRows, kAct});
    EXPECT_TRUE(SameBytes(a, b));
    const fs::path again = dir_ / (name + "_again.safetensors");
    ExportAgent(*fresh, again, {{"env_id", "test"}});
    EXPECT_EQ(ReadBytes(again), ReadBytes(path));
  }
  // A SAC export into TD3 (and into PBAC) is refused at the algorithm key.
  const fs::path sac = dir_ / "sac.safetensors";
  for (const char* other : {"td3", "pbac"}) {
    std::unique_ptr<agents::Agent> agent = SmallAlgorithm(other)->Make(
        {.obs_dim = kObs, .act_dim = kAct, .num_envs = 1, .max_eval_batch = kEvalRows,
         .batch_size = kBatch});
    ExpectError([&] { ImportAgent(*agent, sac); }, core::ErrorKind::kInputData, sac,
                fmt::format("metadata algorithm is \"sac\", but the agent has \"{}\"", other));
  }
}

}  // namespace
}  // namespace pbac::modelio
