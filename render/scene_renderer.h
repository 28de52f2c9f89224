// MuJoCo states drawn into RGB frames offscreen (MuJoCo's own renderer in a GlContext): a grid
// of tiles, one per env, each with two lines of text at its top left.
//
//   render::GlContext gl = render::GlContext::Create();
//   render::SceneRenderer r(task.model(), {.tile_width = 320, .tile_height = 240, .tiles = 4});
//   r.DrawTile(0, *data, "step 12", "return 3.4");
//   const std::vector<uint8_t>& rgb = r.ReadFrame();   // height x width x 3, top row first
//
// A tile not drawn again keeps what was drawn last (the frame buffer is only cleared tile by
// tile), so an env whose episode ended can stay frozen on its last state. Needs the GlContext
// current on the calling thread for its whole life.
#pragma once

#include <mujoco/mujoco.h>

#include <cstdint>
#include <string>
#include <vector>

namespace pbac::render {

struct SceneOptions {
  int tile_width = 320;
  int tile_height = 240;
  int tiles = 1;
  // A camera of the model by name; empty: a camera tracking the first body, at a distance set
  // from the model's extent (at most 3.5 m).
  std::string camera;
};

class SceneRenderer {
 public:
  // core::Error(kUsage) for sizes out of range or an unknown camera (naming the model's cameras).
  SceneRenderer(const mjModel& model, const SceneOptions& options);
  ~SceneRenderer();
  SceneRenderer(const SceneRenderer&) = delete;
  SceneRenderer& operator=(const SceneRenderer&) = delete;

  int width() const { return width_; }    // columns x tile_width
  int height() const { return height_; }  // rows x tile_height

  void DrawTile(int tile, const mjData& data, const std::string& line1, const std::string& line2);
  const std::vector<uint8_t>& ReadFrame();

 private:
  SceneOptions options_;
  int columns_ = 1, width_ = 0, height_ = 0;
  mjModel* model_ = nullptr;  // a copy with the offscreen buffer sized to the frame
  mjvScene scene_{};
  mjvCamera camera_{};
  mjvOption option_{};
  mjrContext context_{};
  std::vector<uint8_t> bottom_up_, frame_;
};

}  // namespace pbac::render
