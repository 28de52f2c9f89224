#include "render/scene_renderer.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/config.h"
#include "core/error.h"
#include "core/strings.h"

namespace pbac::render {

SceneRenderer::SceneRenderer(const mjModel& model, const SceneOptions& options) : options_(options) {
  core::RequireConfig(options.tile_width >= 16 && options.tile_width <= 4096 && options.tile_width % 2 == 0,
                      "--width", options.tile_width, "an even integer in [16, 4096]");
  core::RequireConfig(options.tile_height >= 16 && options.tile_height <= 4096 && options.tile_height % 2 == 0,
                      "--height", options.tile_height, "an even integer in [16, 4096]");
  core::RequireConfig(options.tiles >= 1 && options.tiles <= 64, "tiles (--episodes)", options.tiles,
                      "an integer in [1, 64]");
  columns_ = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(options.tiles))));
  const int rows = (options.tiles + columns_ - 1) / columns_;
  width_ = columns_ * options.tile_width;
  height_ = rows * options.tile_height;
  model_ = mj_copyModel(nullptr, &model);
  PBAC_CHECK(model_ != nullptr, "mj_copyModel failed");
  model_->vis.global.offwidth = width_;
  model_->vis.global.offheight = height_;

  mjv_defaultCamera(&camera_);
  if (options.camera.empty()) {
    camera_.type = mjCAMERA_TRACKING;
    camera_.trackbodyid = model_->nbody > 1 ? 1 : 0;
    // The extent includes the floor plane: capped, so that a walker is not a speck.
    camera_.distance = std::min(1.6 * model_->stat.extent, 3.5);
    camera_.elevation = -15;
    camera_.azimuth = 90;
  } else {
    const int id = mj_name2id(model_, mjOBJ_CAMERA, options.camera.c_str());
    if (id < 0) {
      std::vector<std::string> names;
      for (int c = 0; c < model_->ncam; ++c) names.emplace_back(mj_id2name(model_, mjOBJ_CAMERA, c));
      mj_deleteModel(model_);
      core::Fail(core::ErrorKind::kUsage, "--camera {}: the model has no such camera; expected one of: {}",
                 options.camera, names.empty() ? "(none; leave --camera out)" : core::JoinComma(names));
    }
    camera_.type = mjCAMERA_FIXED;
    camera_.fixedcamid = id;
  }
  mjv_defaultOption(&option_);
  mjv_defaultScene(&scene_);
  mjv_makeScene(model_, &scene_, 2000);
  mjr_defaultContext(&context_);
  mjr_makeContext(model_, &context_, mjFONTSCALE_100);
  mjr_setBuffer(mjFB_OFFSCREEN, &context_);
  if (context_.currentBuffer != mjFB_OFFSCREEN) {
    core::Fail(core::ErrorKind::kIo, "MuJoCo's renderer has no offscreen buffer in this OpenGL context");
  }
  bottom_up_.resize(static_cast<size_t>(width_) * height_ * 3);
  frame_.resize(bottom_up_.size());
}

SceneRenderer::~SceneRenderer() {
  mjr_freeContext(&context_);
  mjv_freeScene(&scene_);
  mj_deleteModel(model_);
}

void SceneRenderer::DrawTile(int tile, const mjData& data, const std::string& line1,
                             const std::string& line2) {
  PBAC_CHECK(tile >= 0 && tile < options_.tiles, "tile {} of {}", tile, options_.tiles);
  const int column = tile % columns_, row = tile / columns_;
  // OpenGL's origin is the bottom left: tile 0 is the top-left one of the frame.
  const mjrRect viewport{column * options_.tile_width, height_ - (row + 1) * options_.tile_height,
                         options_.tile_width, options_.tile_height};
  // mjv_updateScene reads the state only; its parameter is not const in MuJoCo's C API.
  mjv_updateScene(model_, const_cast<mjData*>(&data), &option_, nullptr, &camera_, mjCAT_ALL, &scene_);
  mjr_render(viewport, &scene_, &context_);
  mjr_overlay(mjFONT_NORMAL, mjGRID_TOPLEFT, viewport, line1.c_str(), line2.c_str(), &context_);
}

const std::vector<uint8_t>& SceneRenderer::ReadFrame() {
  mjr_readPixels(bottom_up_.data(), nullptr, {0, 0, width_, height_}, &context_);
  const size_t row_bytes = static_cast<size_t>(width_) * 3;
  for (int y = 0; y < height_; ++y) {
    std::memcpy(frame_.data() + static_cast<size_t>(y) * row_bytes,
                bottom_up_.data() + static_cast<size_t>(height_ - 1 - y) * row_bytes, row_bytes);
  }
  return frame_;
}

}  // namespace pbac::render
