// The C++ side of tests/python/test_vec_env.py: steps a vecenv::VecEnv with the actions of a
// file and writes everything it returned, so that the Python binding can be compared with the
// engine bit for bit.
//   vec_env_reference ENV NUM_ENVS SEED THREADS STEPS ACTIONS.f32 OUT.bin
// ACTIONS.f32: STEPS x NUM_ENVS x act_dim float32. OUT.bin: the reset observations, then per
// step obs, final_obs (float32), reward (float32), terminated, truncated (uint8).
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/parallel.h"
#include "vecenv/registry.h"
#include "vecenv/vec_env.h"

int main(int argc, char** argv) {
  using namespace pbac;
  if (argc != 8) {
    std::fprintf(stderr, "usage: %s ENV NUM_ENVS SEED THREADS STEPS ACTIONS.f32 OUT.bin\n", argv[0]);
    return 2;
  }
  try {
    const int n = std::stoi(argv[2]), threads = std::stoi(argv[4]), steps = std::stoi(argv[5]);
    vecenv::VecEnv envs(vecenv::MakeTask(argv[1]), {.num_envs = n, .seed = std::stoull(argv[3])});
    core::ThreadPool pool(threads);
    vecenv::StepBuffers buf(envs);
    const int act_dim = envs.spec().act_dim;
    std::vector<float> actions(static_cast<size_t>(steps) * n * act_dim);
    std::ifstream in(argv[6], std::ios::binary);
    in.read(reinterpret_cast<char*>(actions.data()), static_cast<std::streamsize>(actions.size() * sizeof(float)));
    if (!in || in.peek() != EOF) {
      std::fprintf(stderr, "vec_env_reference: %s: expected %zu float32 actions\n", argv[6], actions.size());
      return 2;
    }
    std::ofstream out(argv[7], std::ios::binary);
    const auto write = [&](const auto& v) {
      out.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(v[0])));
    };
    envs.Reset(pool, buf.obs_view());
    write(buf.obs);
    for (int t = 0; t < steps; ++t) {
      envs.Step(pool, {actions.data() + static_cast<size_t>(t) * n * act_dim, n, act_dim}, buf.view());
      write(buf.obs);
      write(buf.final_obs);
      write(buf.reward);
      write(buf.terminated);
      write(buf.truncated);
    }
    out.close();
    if (!out) {
      std::fprintf(stderr, "vec_env_reference: cannot write %s\n", argv[7]);
      return 4;
    }
  } catch (const core::Error& e) {
    std::fprintf(stderr, "vec_env_reference: %s\n", e.what());
    return e.exit_code();
  }
  return 0;
}
