// MuJoCo process setup, model compilation from embedded MJCF, and RAII handles.
//
//   vecenv::ModelPtr model = vecenv::CompileModel("hopper.xml", hopper_xml_text);
//   vecenv::DataPtr data = vecenv::MakeData(*model);
//
// MuJoCo's error and warning hooks are process-global. InstallMujocoHandlers() sets them once
// (every function here calls it first): warnings go to the pbac logger at debug level (the
// physics faults they announce are counted by VecEnv, so they are data, not log noise); a fatal
// mju_error logs the message with the env index being stepped and exits with code 70. Nothing
// prompts for Enter and no MUJOCO_LOG.TXT is written.
#pragma once

#include <memory>
#include <span>
#include <string_view>

#include <mujoco/mujoco.h>

namespace pbac::vecenv {

struct MjModelDeleter {
  void operator()(const mjModel* m) const { mj_deleteModel(const_cast<mjModel*>(m)); }
};
struct MjDataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
// One compiled model, shared read-only by every env that runs it.
using ModelPtr = std::shared_ptr<const mjModel>;
using DataPtr = std::unique_ptr<mjData, MjDataDeleter>;

void InstallMujocoHandlers();

// One MJCF file held in memory: its name (as an <include file="..."> names it) and its text.
struct ModelText {
  std::string_view file_name;
  std::string_view xml;
};

// Compiles MJCF text held in memory. `file_name` names it in MuJoCo's messages. `includes` are
// further files the text may <include> by name (the shared Meta-World arm): they go into the
// same MuJoCo virtual file system, where MuJoCo 2.2.2 resolves includes. Throws
// core::Error(kInputData) with MuJoCo's message (which carries the XML line) on failure.
// Not thread-safe (MuJoCo's compiler swaps global handlers): call from the main thread.
ModelPtr CompileModel(std::string_view file_name, std::string_view xml,
                      std::span<const ModelText> includes = {});

DataPtr MakeData(const mjModel& model);

// The env index being stepped on this thread, named in fatal-error messages (-1: none). Inline:
// it is set around every env step.
inline thread_local int current_env_index = -1;
inline void SetCurrentEnvIndex(int env_index) { current_env_index = env_index; }

// Sum of the warning counters that mean this episode's physics can no longer be trusted: MuJoCo
// reset the state itself (bad qpos, qvel or qacc), or the contact or constraint capacity of the
// model's <size> was exceeded (contacts were dropped). Our own resets call mj_resetData, which
// zeroes the counters, so a non-zero value means such an event happened since the last reset.
// Inline: it runs after every substep of every env.
inline int PhysicsFaultWarnings(const mjData& d) {
  return d.warning[mjWARN_BADQPOS].number + d.warning[mjWARN_BADQVEL].number +
         d.warning[mjWARN_BADQACC].number + d.warning[mjWARN_CONTACTFULL].number +
         d.warning[mjWARN_CNSTRFULL].number;
}

// "MuJoCo 2.2.2"
std::string_view MujocoVersionString();

}  // namespace pbac::vecenv
