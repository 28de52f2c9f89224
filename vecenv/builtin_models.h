// The MJCF files of vecenv/models/, embedded in the binary at build time, so that no path is
// opened at run time. A task's line in vecenv/tasks/tasks.inc names its file; the task's
// factory compiles it through LoadTaskModel (vecenv/mujoco_task.h).
#pragma once

#include <span>
#include <string_view>

#include "vecenv/mujoco_model.h"

namespace pbac::vecenv {

// Every embedded file, named as in vecenv/models/ ("hopper.xml"), in file-name order.
std::span<const ModelText> BuiltinModels();

// The text of the embedded file `file_name`. A name that is not embedded is a bug of the task
// list (PBAC_CHECK: kInternal naming it).
std::string_view BuiltinModelXml(std::string_view file_name);

}  // namespace pbac::vecenv
