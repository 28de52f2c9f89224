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

// One pass over an agent's named state that either writes it into a checkpoint or reads it
// back: an algorithm lists its state once (Agent::VisitState), so its save and its load cannot
// disagree on a name, an order or a member. The sections are those the SaveState/LoadState
// pairs above write: `name` under the visit's prefix (core::SectionName), in visit order.
//
//   void VisitState(StateVisit& v) override {
//     v.Part("critic", critics_).Part("actor", actor_).Here(noise_).Value("updates", updates_);
//   }
class StateVisit {
 public:
  StateVisit(core::CheckpointWriter& w, std::string_view prefix) : writer_(&w), prefix_(prefix) {}
  StateVisit(const core::CheckpointReader& r, std::string_view prefix)
      : reader_(&r), prefix_(prefix) {}

  bool loading() const { return reader_ != nullptr; }
  std::string Name(std::string_view field) const { return SectionName(prefix_, field); }

  // A component with SaveState(writer, prefix) const / LoadState(reader, prefix), its sections
  // under prefix.name.
  template <class Component>
  StateVisit& Part(std::string_view name, Component& c) {
    return In(Name(name), c);
  }
  // The same for a component that names its sections itself, directly under the prefix.
  template <class Component>
  StateVisit& Here(Component& c) {
    return In(prefix_, c);
  }
  // A trivially copyable value (a counter, an array of last metrics) as one section.
  template <class T>
  StateVisit& Value(std::string_view name, T& value) {
    if (loading()) {
      value = core::ReadValue<T>(*reader_, Name(name));
    } else {
      core::AddValue(*writer_, Name(name), value);
    }
    return *this;
  }
  // Floats as one section, exact size (the writer keeps a view: `x` must outlive the checkpoint
  // writer).
  StateVisit& Array(std::string_view name, std::span<float> x);
  // An Adam state's sections under prefix.name (SaveAdam).
  StateVisit& Adam(std::string_view name, kernels::AdamState& adam);
  // RNG stream positions as one section (SaveStreams).
  StateVisit& Streams(std::string_view name, std::span<core::RngStream> streams);

 private:
  template <class Component>
  StateVisit& In(const std::string& prefix, Component& c) {
    if (loading()) {
      c.LoadState(*reader_, prefix);
    } else {
      c.SaveState(*writer_, prefix);
    }
    return *this;
  }

  core::CheckpointWriter* writer_ = nullptr;
  const core::CheckpointReader* reader_ = nullptr;
  std::string prefix_;
};

}  // namespace pbac::agents
