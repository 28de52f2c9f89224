// `pbac train --help` (and -h): usage, the sections and the most used keys of the settings
// registry (run::RegisterRunSettings, so defaults and ranges cannot drift from what is
// enforced), the train-only flags, and where to find every key (`--help-keys`).
#pragma once

#include <span>
#include <string>

namespace pbac::app {

// The help text. `flags` are the other arguments: a --model.name among them picks the
// algorithm whose keys (and defaults) are shown; anything else is ignored. An unknown
// --model.name: core::Error(kUsage).
std::string TrainHelpText(std::span<const std::string> flags);

}  // namespace pbac::app
