// logging.video_every: while pbac train runs, the first episode of the first evaluation at or
// after every multiple of video_every env steps is rendered (render/) into the run folder as
// videos/step_NNNNNNNNN.mp4. Rendering only watches the evaluation: the run's numbers are the
// same with or without it. The GL context is made by the constructor, before training starts
// (a machine without one fails at once), on the training thread.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>

#include "agents/train/trainer.h"
#include "render/gl_context.h"
#include "render/scene_renderer.h"
#include "render/video_writer.h"
#include "vecenv/mujoco_task.h"

namespace pbac::app {

class TrainingVideoSink : public train::TrainSink {
 public:
  // `every` > 0; `next_step`: the first step a video is due at (a resumed run's next multiple).
  TrainingVideoSink(const vecenv::MujocoTask& task, std::filesystem::path folder, int64_t every,
                    int64_t next_step);
  train::EvalObserver ObserveEval(int64_t global_step) override;
  void OnEval(const train::EvalRecord& eval) override;

 private:
  const vecenv::MujocoTask& task_;
  std::filesystem::path folder_;
  int64_t every_, next_step_;
  int fps_;
  render::GlContext gl_;
  std::unique_ptr<render::SceneRenderer> renderer_;
  std::unique_ptr<render::VideoWriter> video_;  // the one being recorded
};

}  // namespace pbac::app
