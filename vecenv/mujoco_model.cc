#include "vecenv/mujoco_model.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>

#include "core/error.h"
#include "core/log.h"

namespace pbac::vecenv {
namespace {

void OnMujocoWarning(const char* message) { core::Log().debug("mujoco warning: {}", message); }

// mju_error must not return. Throwing through MuJoCo's C frames is undefined, so log and exit.
[[noreturn]] void OnMujocoError(const char* message) {
  core::Log().critical("MuJoCo fatal error (env {}): {}", current_env_index, message);
  core::Log().flush();
  std::fflush(nullptr);
  std::_Exit(core::ExitCode(core::ErrorKind::kInternal));
}

struct VfsDeleter {
  void operator()(mjVFS* vfs) const {
    mj_deleteVFS(vfs);
    delete vfs;
  }
};

}  // namespace

void InstallMujocoHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_warning = OnMujocoWarning;
    mju_user_error = OnMujocoError;
  });
}

ModelPtr CompileModel(std::string_view file_name, std::string_view xml,
                      std::span<const ModelText> includes) {
  InstallMujocoHandlers();
  // mjVFS is ~2 MB of fixed arrays: keep it off the stack.
  std::unique_ptr<mjVFS, VfsDeleter> vfs(new mjVFS);
  mj_defaultVFS(vfs.get());
  const auto add = [&vfs](const std::string& name, std::string_view text) {
    if (mj_makeEmptyFileVFS(vfs.get(), name.c_str(), static_cast<int>(text.size())) != 0) {
      core::Fail(core::ErrorKind::kInternal, "cannot create in-memory file {}", name);
    }
    const int index = mj_findFileVFS(vfs.get(), name.c_str());
    std::memcpy(vfs->filedata[index], text.data(), text.size());
  };
  const std::string name(file_name);
  add(name, xml);
  for (const ModelText& include : includes) add(std::string(include.file_name), include.xml);

  char error[1024] = {};
  mjModel* model = mj_loadXML(name.c_str(), vfs.get(), error, sizeof(error));
  if (model == nullptr) {
    std::string message(error);
    for (char& c : message) {
      if (c == '\n') c = ' ';
    }
    core::Fail(core::ErrorKind::kInputData, "cannot compile model {}: {}", name, message);
  }
  return ModelPtr(model, MjModelDeleter{});
}

DataPtr MakeData(const mjModel& model) {
  InstallMujocoHandlers();
  mjData* d = mj_makeData(&model);
  PBAC_CHECK(d != nullptr, "mj_makeData failed");
  return DataPtr(d);
}

std::string_view MujocoVersionString() {
  static const std::string version = std::string("MuJoCo ") + mj_versionString();
  return version;
}

}  // namespace pbac::vecenv
