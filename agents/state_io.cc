#include "agents/state_io.h"

#include <vector>

namespace pbac::agents {

// The stored struct must have no padding: equal states give equal checkpoint bytes.
static_assert(sizeof(core::RngStream::State) == 8 + 4 * 8 + 4 + 4 + 8);

void SaveAdam(core::CheckpointWriter& w, std::string_view prefix, const kernels::AdamState& adam) {
  core::AddArray(w, SectionName(prefix, "adam.m"), std::span<const float>(adam.m));
  core::AddArray(w, SectionName(prefix, "adam.v"), std::span<const float>(adam.v));
  core::AddValue(w, SectionName(prefix, "adam.step"), adam.step);
}

void LoadAdam(const core::CheckpointReader& r, std::string_view prefix, kernels::AdamState& adam) {
  core::ReadArray(r, SectionName(prefix, "adam.m"), std::span<float>(adam.m));
  core::ReadArray(r, SectionName(prefix, "adam.v"), std::span<float>(adam.v));
  adam.step = core::ReadValue<int64_t>(r, SectionName(prefix, "adam.step"));
}

void SaveStreams(core::CheckpointWriter& w, std::string_view name,
                 std::span<const core::RngStream> streams) {
  std::vector<core::RngStream::State> states;
  states.reserve(streams.size());
  for (const core::RngStream& s : streams) states.push_back(s.state());
  w.AddCopy(name, std::as_bytes(std::span<const core::RngStream::State>(states)));
}

void LoadStreams(const core::CheckpointReader& r, std::string_view name,
                 std::span<core::RngStream> streams) {
  std::vector<core::RngStream::State> states(streams.size());
  core::ReadArray(r, name, std::span<core::RngStream::State>(states));
  for (size_t i = 0; i < streams.size(); ++i) streams[i].set_state(states[i]);
}

StateVisit& StateVisit::Array(std::string_view name, std::span<float> x) {
  if (loading()) {
    core::ReadArray(*reader_, Name(name), x);
  } else {
    core::AddArray(*writer_, Name(name), std::span<const float>(x));
  }
  return *this;
}

StateVisit& StateVisit::Adam(std::string_view name, kernels::AdamState& adam) {
  if (loading()) {
    LoadAdam(*reader_, Name(name), adam);
  } else {
    SaveAdam(*writer_, Name(name), adam);
  }
  return *this;
}

StateVisit& StateVisit::Streams(std::string_view name, std::span<core::RngStream> streams) {
  if (loading()) {
    LoadStreams(*reader_, Name(name), streams);
  } else {
    SaveStreams(*writer_, Name(name), streams);
  }
  return *this;
}

}  // namespace pbac::agents
