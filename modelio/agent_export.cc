#include "modelio/agent_export.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "core/error.h"
#include "core/log.h"

namespace pbac::modelio {
namespace {

namespace fs = std::filesystem;

template <typename... Args>
[[noreturn]] void Refuse(const fs::path& path, fmt::format_string<Args...> format, Args&&... args) {
  RefuseSafetensors(path, fmt::format(format, std::forward<Args>(args)...));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Agents

namespace {

// One tensor of an export: a view into the agent's parameters.
struct AgentTensor {
  std::string name;
  std::vector<int64_t> shape;
  std::span<float> values;
};

std::vector<AgentTensor> TensorsOf(const agents::ExportLayout& layout) {
  std::vector<AgentTensor> tensors;
  for (const agents::ExportedNetwork& net : layout.networks) {
    const kernels::EnsembleMlpShape& s = net.shape;
    PBAC_CHECK(net.params.size() == static_cast<size_t>(s.NumParams()),
               "export of {}: {} floats for {} parameters", net.name, net.params.size(),
               s.NumParams());
    PBAC_CHECK(net.member_names || s.num_members == 1, "export of {}: {} members need names",
               net.name, s.num_members);
    for (int k = 0; k < s.num_members; ++k) {
      const std::string prefix = net.member_names ? fmt::format("{}.{}", net.name, k) : net.name;
      for (int l = 0; l < s.num_layers; ++l) {
        const int64_t out = s.LayerOutDim(l), in = s.LayerInDim(l);
        tensors.push_back({fmt::format("{}.{}.weight", prefix, l), {out, in},
                           net.params.subspan(s.WeightOffset(l, k), out * in)});
        tensors.push_back({fmt::format("{}.{}.bias", prefix, l), {out},
                           net.params.subspan(s.BiasOffset(l, k), out)});
      }
    }
  }
  for (const agents::ExportedArray& a : layout.arrays) {
    tensors.push_back({a.name, {static_cast<int64_t>(a.values.size())}, a.values});
  }
  return tensors;
}

// The reserved metadata that must match, in the order ImportAgent checks it.
std::vector<std::pair<std::string, std::string>> CheckedMetadata(
    const agents::ExportLayout& layout) {
  const auto b = [](bool v) { return std::string(v ? "true" : "false"); };
  std::vector<std::pair<std::string, std::string>> meta = {
      {"format_version", kPbacSafetensorsFormat},
      {"algorithm", layout.algorithm},
      {"obs_dim", std::to_string(layout.obs_dim)},
      {"act_dim", std::to_string(layout.act_dim)}};
  for (const agents::ExportedNetwork& net : layout.networks) {
    if (net.is_target) continue;  // its topology is the online network's
    const kernels::EnsembleMlpShape& s = net.shape;
    meta.emplace_back(net.name + "_hidden_dim", std::to_string(s.hidden_dim));
    meta.emplace_back(net.name + "_num_layers", std::to_string(s.num_layers));
    meta.emplace_back(net.name + "_activation",
                      s.activation == kernels::Activation::kCrelu ? "crelu" : "relu");
    meta.emplace_back(net.name + "_layer_norm", b(s.layer_norm));
  }
  meta.insert(meta.end(), layout.metadata.begin(), layout.metadata.end());
  return meta;
}

}  // namespace

void ExportAgent(agents::Agent& agent, const fs::path& path, const SafetensorsMetadata& metadata) {
  const agents::ExportLayout layout = agent.Export();
  SafetensorsMetadata all = metadata;
  std::vector<std::pair<std::string, std::string>> reserved = CheckedMetadata(layout);
  reserved.insert(reserved.end(), layout.informational.begin(), layout.informational.end());
  for (auto& [key, value] : reserved) {
    if (!all.emplace(key, value).second) {
      core::Fail(core::ErrorKind::kUsage, "{}: metadata key '{}' is reserved for the export",
                 path.string(), key);
    }
  }
  std::vector<SafetensorsF32> tensors;
  for (const AgentTensor& t : TensorsOf(layout)) tensors.push_back({t.name, t.shape, t.values});
  WriteSafetensors(path, tensors, all);
}

void ImportAgent(agents::Agent& agent, const fs::path& path) {
  const SafetensorsFile file = SafetensorsFile::Read(path);
  const SafetensorsMetadata& meta = file.metadata();
  const auto format = meta.find("format_version");
  if (format == meta.end()) {
    Refuse(path, "not a pbac export: no metadata format_version (expected \"{}\")",
           kPbacSafetensorsFormat);
  }
  if (format->second != kPbacSafetensorsFormat) {
    Refuse(path, "metadata format_version is \"{}\", expected \"{}\"", format->second,
           kPbacSafetensorsFormat);
  }
  const agents::ExportLayout layout = agent.Export();
  for (const auto& [key, expected] : CheckedMetadata(layout)) {
    const auto it = meta.find(key);
    if (it == meta.end()) Refuse(path, "metadata has no {} (the agent has {})", key, expected);
    if (it->second != expected) {
      Refuse(path, "metadata {} is \"{}\", but the agent has \"{}\"", key, it->second, expected);
    }
  }

  const std::vector<AgentTensor> tensors = TensorsOf(layout);
  std::set<std::string_view> expected_names;
  for (const AgentTensor& t : tensors) {
    if (file.Find(t.name) == nullptr) Refuse(path, "missing tensor '{}'", t.name);
    expected_names.insert(t.name);
  }
  for (const std::string& name : file.names()) {
    if (!expected_names.contains(name)) {
      Refuse(path, "unexpected tensor '{}' (not part of a {} {} export)", name,
             layout.algorithm, kPbacSafetensorsFormat);
    }
  }

  if (!file.checksummed()) {
    core::Log().warn("{}: no checksums (written by a pbac before they were stored): its data "
                     "cannot be verified; export it again to add them", path.string());
  }
  // Stage everything, then commit: the agent is untouched if any tensor is refused.
  std::vector<std::vector<float>> staged;
  for (const AgentTensor& t : tensors) {
    staged.emplace_back(t.values.size());
    file.ReadF32(t.name, t.shape, staged.back());
    const auto bad = std::find_if(staged.back().begin(), staged.back().end(),
                                  [](float v) { return !std::isfinite(v); });
    if (bad != staged.back().end()) {
      const auto index = static_cast<int64_t>(bad - staged.back().begin());
      const std::string at = t.shape.size() == 2
          ? fmt::format(" (row {}, column {})", index / t.shape[1], index % t.shape[1]) : "";
      throw core::Error(core::ErrorKind::kNumerical,
                        fmt::format("{}: tensor '{}' holds {} at element {}{}: a model with "
                                    "non-finite weights cannot act", path.string(), t.name,
                                    std::isnan(*bad) ? "nan" : (*bad > 0 ? "inf" : "-inf"),
                                    index, at));
    }
  }
  for (size_t i = 0; i < tensors.size(); ++i) {
    std::copy(staged[i].begin(), staged[i].end(), tensors[i].values.begin());
  }
}

}  // namespace pbac::modelio
