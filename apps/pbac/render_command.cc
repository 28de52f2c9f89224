#include "apps/pbac/render_command.h"

#include <cstdio>
#include <filesystem>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "run/model_file_record.h"
#include "run/trained_run.h"
#include "core/config.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/paths.h"
#include "render/gl_context.h"
#include "render/scene_renderer.h"
#include "render/video_writer.h"
#include "vecenv/mujoco_task.h"
#include "vecenv/registry.h"
#include "vecenv/vec_env.h"

namespace pbac::app {

namespace fs = std::filesystem;

int RunRenderCommand(const RenderArgs& args) {
  const fs::path dir = args.model.run_dir;
  run::RunConfig run = run::LoadRunConfig(dir);
  run::RequireUnchangedModelFile(dir, "pbac render", args.model.allow_changed_model);
  core::RequireConfig(args.episodes >= 1 && args.episodes <= 64, "--episodes", args.episodes,
                      "an integer in [1, 64] (one tile each)");
  run.trainer.eval_episodes = args.episodes;
  if (args.seed) {
    core::RequireConfig(*args.seed >= 0, "--seed", *args.seed, "an integer >= 0");
    run.seed = *args.seed;
    run.trainer.seed = static_cast<uint64_t>(*args.seed);
  }
  const fs::path out = args.out.empty() ? dir / "video.mp4" : fs::path(args.out);
  const bool frames = args.out.ends_with('/') || fs::is_directory(out);
  if (frames) core::RequireOutputFolder("--out", out);
  else core::RequireOutputFile("--out", out);

  const auto task = vecenv::MakeTask(run.env_name, run.task_options);
  const auto* mujoco_task = dynamic_cast<const vecenv::MujocoTask*>(task.get());
  if (mujoco_task == nullptr) {
    core::Fail(core::ErrorKind::kUsage, "{} has no MuJoCo model (its physics is computed in closed "
               "form), so it cannot be rendered", run.env_name);
  }
  const int fps = args.fps.value_or(render::FramesPerSecond(task->spec().dt()));
  core::RequireConfig(fps >= 1 && fps <= 240, "--fps", fps, "an integer in [1, 240]");

  render::GlContext gl = render::GlContext::Create();
  render::SceneRenderer renderer(mujoco_task->model(), {.tile_width = args.width,
                                                        .tile_height = args.height,
                                                        .tiles = args.episodes,
                                                        .camera = args.camera});
  const run::ModelSource source = run::ChooseModel(dir, args.model.checkpoint);
  core::ThreadPool pool(1);
  auto trainer = run::LoadTrainedRun(dir, run, source);
  SayWhich("render", source);
  render::VideoWriter video(out, {.width = renderer.width(), .height = renderer.height(), .fps = fps});
  const train::EvalRecord eval = trainer->Evaluate(
      pool, 0, 0, [&](const vecenv::VecEnv& envs, const train::EvalRecord& so_far,
                      std::span<const uint8_t> done) {
        for (int i = 0; i < envs.num_envs(); ++i) {
          // An env whose episode has ended was reset into one the evaluation does not count:
          // its tile stays on the last state drawn.
          if (done[i]) continue;
          const auto& env = dynamic_cast<const vecenv::MujocoEnvInstance&>(envs.env(i));
          renderer.DrawTile(i, *env.data(), fmt::format("step {}", so_far.lengths[i]),
                            fmt::format("return {:.1f}", so_far.returns[i]));
        }
        video.Add(renderer.ReadFrame());
      });
  video.Finish();
  const nlohmann::json summary{{"run", dir.string()},
                               {"env", run.env_name},
                               {"model", source.path.string()},
                               {"seed", run.seed},
                               {"out", out.string()},
                               {"frames", video.frames()},
                               {"width", renderer.width()},
                               {"height", renderer.height()},
                               {"fps", fps},
                               {"gl", gl.backend()},
                               {"mean_return", eval.mean_return()},
                               {"returns", eval.returns},
                               {"lengths", eval.lengths}};
  std::printf("%s\n", summary.dump(2).c_str());
  return 0;
}

}  // namespace pbac::app
