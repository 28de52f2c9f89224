#include "apps/pbac/training_video.h"

#include <utility>

#include <fmt/format.h>

#include "core/error.h"
#include "vecenv/vec_env.h"

namespace pbac::app {

TrainingVideoSink::TrainingVideoSink(const vecenv::MujocoTask& task, std::filesystem::path folder,
                                     int64_t every, int64_t next_step)
    : task_(task), folder_(std::move(folder)), every_(every), next_step_(next_step),
      fps_(render::FramesPerSecond(task.spec().dt())),
      gl_(render::GlContext::Create()),
      renderer_(std::make_unique<render::SceneRenderer>(task.model(), render::SceneOptions{})) {}

train::EvalObserver TrainingVideoSink::ObserveEval(int64_t global_step) {
  if (global_step < next_step_) return {};
  next_step_ = (global_step / every_ + 1) * every_;
  std::error_code ec;
  std::filesystem::create_directories(folder_, ec);
  if (ec) core::Fail(core::ErrorKind::kIo, "{}: cannot create the folder: {}", folder_.string(), ec.message());
  video_ = std::make_unique<render::VideoWriter>(
      folder_ / fmt::format("step_{:09d}.mp4", global_step),
      render::VideoOptions{.width = renderer_->width(), .height = renderer_->height(), .fps = fps_});
  return [this](const vecenv::VecEnv& envs, const train::EvalRecord& so_far,
                std::span<const uint8_t> done) {
    if (done[0] || video_ == nullptr) return;  // the first episode only
    const auto& env = dynamic_cast<const vecenv::MujocoEnvInstance&>(envs.env(0));
    renderer_->DrawTile(0, *env.data(), fmt::format("step {}", so_far.lengths[0]),
                        fmt::format("return {:.1f}", so_far.returns[0]));
    video_->Add(renderer_->ReadFrame());
  };
}

void TrainingVideoSink::OnEval(const train::EvalRecord& /*eval*/) {
  if (video_ == nullptr) return;
  video_->Finish();
  video_.reset();
}

}  // namespace pbac::app
