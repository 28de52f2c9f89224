#include "agents/train/provenance.h"

#include <string>

#include "core/cpu_features.h"
#include "core/parallel.h"
#include "vecenv/mujoco_model.h"

#ifndef PBAC_BUILD_TYPE
#define PBAC_BUILD_TYPE "unknown"
#endif
#ifndef PBAC_BUILD_FLAGS
#define PBAC_BUILD_FLAGS "unknown"
#endif
#ifndef PBAC_EIGEN_VERSION
#define PBAC_EIGEN_VERSION "unknown"
#endif

namespace pbac::train {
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

}  // namespace

nlohmann::json Provenance(int threads) {
  return {{"pbac_version", "0.1.0"},
          {"compiler", Compiler()},
          {"build_type", PBAC_BUILD_TYPE},
          {"build_flags", PBAC_BUILD_FLAGS},
          {"mujoco", std::string(vecenv::MujocoVersionString())},
          {"eigen", PBAC_EIGEN_VERSION},
          {"tbb", core::ThreadPool::VersionString()},
          {"cpu", std::string(core::CpuModelName())},
          {"isa", std::string(core::IsaName(core::ActiveIsa()))},
          {"hardware_threads", core::ThreadPool::HardwareConcurrency()},
          {"threads", threads}};
}

}  // namespace pbac::train
