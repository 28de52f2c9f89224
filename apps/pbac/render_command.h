// pbac render: a run's evaluation episodes as a video (MP4) or PNG frames, rendered offscreen by
// MuJoCo (render/): the same episodes and returns as pbac eval with the same seed, one tile per
// episode.
//   pbac render --run DIR [--checkpoint latest|PATH] [--episodes N] [--out video.mp4|frames/]
//               [--width W --height H] [--camera NAME] [--fps F] [--seed S]
#pragma once

#include <optional>
#include <string>

#include "apps/pbac/model_commands.h"

namespace pbac::app {

struct RenderArgs {
  ModelArgs model;
  int episodes = 1;
  std::optional<int64_t> seed;  // default: the run's
  std::string out;              // default: DIR/video.mp4
  int width = 320, height = 240;
  std::string camera;           // default: tracking the first body
  std::optional<int> fps;       // default: the task's control rate (1 / dt), at most 240
};

int RunRenderCommand(const RenderArgs& args);

}  // namespace pbac::app
