// Checkpoint sections of the agent building blocks (core/checkpoint_file.h). Every component
// that changes during training has SaveState(writer, prefix) / LoadState(reader, prefix); its
// sections are named core::SectionName(prefix, field). Loading requires the same configuration (sizes are
// checked section by section: kInputData naming the section); the trainer refuses a changed
// config before it gets here.
#pragma once

#include <span>
#include <string>
#include <string_view>

#include "core/checkpoint_file.h"
#include "core/rng.h"
#include "kernels/optimizers.h"

namespace pbac::agents {

using core::SectionName;

void SaveAdam(core::CheckpointWriter& w, std::string_view prefix, const kernels::AdamState& adam);
void LoadAdam(const core::CheckpointReader& r, std::string_view prefix, kernels::AdamState& adam);

// The states of `streams`, in order, as one section. A state is a position, not a key: load
// into streams built with the same keys (whoever re-keys streams saves what rebuilds the key,
// as PolicyNoise does with its evaluation index).
void SaveStreams(core::CheckpointWriter& w, std::string_view name,
                 std::span<const core::RngStream> streams);
void LoadStreams(const core::CheckpointReader& r, std::string_view name,
                 std::span<core::RngStream> streams);

}  // namespace pbac::agents
