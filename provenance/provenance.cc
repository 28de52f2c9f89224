#include "provenance/provenance.h"

#include <fstream>
#include <iterator>
#include <string>

#include "core/cpu_features.h"
#include "git_info.h"  // generated: PBAC_GIT_COMMIT, PBAC_GIT_DIRTY
#include "core/parallel.h"
#include "core/strings.h"
#include "kernels/gemm.h"
#include "kernels/kernel_isas.h"
#include "vecenv/mujoco_model.h"

#ifndef PBAC_BUILD_TYPE
#define PBAC_BUILD_TYPE "unknown"
#endif
#ifndef PBAC_BUILD_FLAGS
#define PBAC_BUILD_FLAGS "unknown"
#endif

namespace pbac::provenance {
namespace {

std::string Compiler() {
#if defined(__clang__)
  return std::string("clang ") + __clang_version__;
#elif defined(__GNUC__)
  return std::string("gcc ") + __VERSION__;
#else
  return "unknown";
#endif
}

// This process's command line as a shell would take it back (core::ShellQuote). Empty when /proc
// is not there.
std::string CommandLine() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  const std::string raw((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::string line, arg;
  const auto flush = [&] {
    if (!line.empty()) line += ' ';
    line += core::ShellQuote(arg);
    arg.clear();
  };
  for (char c : raw) {
    if (c == '\0') {
      flush();
    } else {
      arg += c;
    }
  }
  return line;
}

}  // namespace

nlohmann::json Collect(int threads) {
  nlohmann::json kernels = nlohmann::json::object();
  for (const kernels::KernelIsa& k : kernels::KernelIsas()) kernels[k.family] = k.isa;
  return {{"pbac_version", "0.1.0"},
          {"compiler", Compiler()},
          {"build_type", PBAC_BUILD_TYPE},
          {"build_flags", PBAC_BUILD_FLAGS},
          {"mujoco", std::string(vecenv::MujocoVersionString())},
          {"gemm", kernels::GemmDescription()},
          {"tbb", core::ThreadPool::VersionString()},
          {"cpu", std::string(core::CpuModelName())},
          {"isa", std::string(core::IsaName(core::ActiveIsa()))},
          {"kernels", kernels},
          {"hardware_threads", core::ThreadPool::HardwareConcurrency()},
          {"threads", threads},
          {"command_line", CommandLine()},
          {"git", std::string(PBAC_GIT_COMMIT).empty()
                      ? nlohmann::json(nullptr)
                      : nlohmann::json{{"commit", PBAC_GIT_COMMIT}, {"dirty", PBAC_GIT_DIRTY}}}};
}

std::string BuildName(const nlohmann::json& provenance) {
  if (!provenance.is_object() || !provenance.contains("git")) return "an unrecorded build";
  const nlohmann::json& git = provenance["git"];
  if (!git.is_object() || !git.contains("commit") || !git["commit"].is_string()) {
    return "an unrecorded build";
  }
  const bool dirty = git.contains("dirty") && git["dirty"].is_boolean() && git["dirty"].get<bool>();
  return git["commit"].get<std::string>() + (dirty ? " (dirty)" : "");
}

}  // namespace pbac::provenance
