// pbac._pbac: the C++ engine for Python (pybind11). This file defines the module, its error
// mapping and vecenv::VecEnv as a Gymnasium-style vector env; python/policy.cc the trained
// policies. python/pbac/__init__.py is the package's public face.
//
// Contract (the docstrings say the same to Python users):
// - step() writes the engine's outputs straight into newly allocated numpy arrays (no second
//   copy; arrays returned earlier are never overwritten) with the GIL released.
// - Same-step autoreset (VecEnv's): when env i's episode ends in step(), obs[i] is already the
//   first observation of its next episode; the observation the episode ended on is
//   info["final_obs"][i], with info["_final_obs"][i] set. terminated and truncated are apart.
// - Actions are agent actions in [-1, 1] (the env scales them by action_scale); float32
//   [num_envs, act_dim]. A wrong shape or a NaN raises pbac.UsageError / pbac.NumericalError
//   (both ValueError), naming the env and dimension, before any env is stepped.
// - core::Error kinds map to pbac exceptions (python/pbac/__init__.py) with the same message.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/parallel.h"
#include "core/strings.h"
#include "python/bindings.h"
#include "vecenv/registry.h"
#include "vecenv/task.h"
#include "vecenv/vec_env.h"

namespace py = pybind11;

namespace pbac::python {
namespace {

using FloatArray = py::array_t<float, py::array::c_style>;
using BoolArray = py::array_t<bool, py::array::c_style>;

class PyVecEnv {
 public:
  PyVecEnv(const std::string& env_id, int num_envs, int threads, uint64_t seed,
           const vecenv::TaskOptions& options)
      : pool_((core::ThreadPool::RequireValidThreadCount("threads", threads), threads)),
        envs_(vecenv::MakeTask(env_id, options), {.num_envs = num_envs, .seed = seed}),
        episode_return_(num_envs, 0.0),
        episode_length_(num_envs, 0) {}

  int num_envs() const { return envs_.num_envs(); }
  const vecenv::TaskSpec& spec() const { return envs_.spec(); }

  py::tuple Reset(std::optional<uint64_t> seed) {
    if (seed) {
      // Fresh envs whose reset streams start from the seed (what Gymnasium's reset(seed=)
      // promises: the same seed, the same episodes, whatever came before).
      envs_ = vecenv::VecEnv(envs_.task(), {.num_envs = num_envs(), .seed = *seed});
    }
    FloatArray obs({num_envs(), spec().obs_dim});
    {
      py::gil_scoped_release release;
      envs_.Reset(pool_, {obs.mutable_data(), num_envs(), spec().obs_dim});
    }
    std::fill(episode_return_.begin(), episode_return_.end(), 0.0);
    std::fill(episode_length_.begin(), episode_length_.end(), 0);
    was_reset_ = true;
    return py::make_tuple(obs, py::dict());
  }

  py::tuple Step(const py::array& actions_in) {
    if (!was_reset_) {
      throw core::Error(core::ErrorKind::kUsage, "step() before reset(): call reset() first");
    }
    const int n = num_envs(), obs_dim = spec().obs_dim, act_dim = spec().act_dim;
    if (actions_in.ndim() != 2 || actions_in.shape(0) != n || actions_in.shape(1) != act_dim) {
      std::vector<std::string> shape;
      for (py::ssize_t d = 0; d < actions_in.ndim(); ++d) shape.push_back(std::to_string(actions_in.shape(d)));
      core::Fail(core::ErrorKind::kUsage, "{}: actions of shape ({}); expected ({}, {}): "
                 "num_envs x act_dim", spec().id, core::JoinComma(shape), n, act_dim);
    }
    const FloatArray actions = FloatArray::ensure(actions_in);
    if (!actions) core::Fail(core::ErrorKind::kUsage, "{}: actions are not numbers", spec().id);
    FloatArray obs({n, obs_dim}), final_obs({n, obs_dim});
    FloatArray reward(n);
    std::vector<uint8_t> terminated(n), truncated(n), physics_reset(n);
    {
      py::gil_scoped_release release;
      envs_.Step(pool_, {actions.data(), n, act_dim},
                 {.obs = {obs.mutable_data(), n, obs_dim},
                  .final_obs = {final_obs.mutable_data(), n, obs_dim},
                  .reward = reward.mutable_data(),
                  .terminated = terminated.data(),
                  .truncated = truncated.data(),
                  .physics_reset = physics_reset.data()});
    }
    BoolArray term(n), trunc(n), ended(n), faulted(n);
    FloatArray ep_return(n);
    py::array_t<int64_t> ep_length(n);
    for (int i = 0; i < n; ++i) {
      episode_return_[i] += reward.data()[i];
      ++episode_length_[i];
      term.mutable_data()[i] = terminated[i] != 0;
      trunc.mutable_data()[i] = truncated[i] != 0;
      ended.mutable_data()[i] = terminated[i] != 0 || truncated[i] != 0;
      faulted.mutable_data()[i] = physics_reset[i] != 0;
      ep_return.mutable_data()[i] = static_cast<float>(episode_return_[i]);
      ep_length.mutable_data()[i] = episode_length_[i];
      if (ended.data()[i]) {
        episode_return_[i] = 0.0;
        episode_length_[i] = 0;
      }
    }
    py::dict info;
    info["final_obs"] = final_obs;
    info["_final_obs"] = ended;
    info["physics_reset"] = faulted;
    // The finished episodes' return and length (RecordEpisodeStatistics' layout: rows with
    // _episode set are valid).
    py::dict episode;
    episode["r"] = ep_return;
    episode["l"] = ep_length;
    info["episode"] = episode;
    info["_episode"] = ended;
    return py::make_tuple(obs, reward, term, trunc, info);
  }

  py::dict Counters() const {
    const vecenv::EnvCounters c = envs_.TotalCounters();
    py::dict d;
    d["steps"] = c.steps;
    d["episodes"] = c.episodes;
    d["physics_resets"] = c.physics_resets;
    d["clipped_action_values"] = c.clipped_action_values;
    return d;
  }

 private:
  core::ThreadPool pool_;
  vecenv::VecEnv envs_;
  std::vector<double> episode_return_;
  std::vector<int64_t> episode_length_;
  bool was_reset_ = false;
};

py::dict SpecDict(const vecenv::TaskSpec& s) {
  py::dict d;
  d["id"] = s.id;
  d["obs_dim"] = s.obs_dim;
  d["act_dim"] = s.act_dim;
  d["action_scale"] = s.action_scale;
  d["frame_skip"] = s.frame_skip;
  d["dt"] = s.dt();
  d["max_episode_steps"] = s.max_episode_steps;
  d["reward_variant"] = s.reward_variant;
  return d;
}

}  // namespace
}  // namespace pbac::python

PYBIND11_MODULE(_pbac, m) {
  using namespace pbac;
  using python::PyVecEnv;
  m.doc() = "pbac's C++ engine (use the pbac package, not this module)";

  // core::Error -> the pbac exception of its kind (set by __init__.py through _set_exceptions),
  // with the same one-line message.
  // A handle kept for the process's life (never released: a py::object destroyed after the
  // interpreter's finalisation would crash at exit).
  static py::handle error_classes;  // dict: exit code -> class
  m.def("_set_exceptions", [](py::dict classes) { error_classes = classes.inc_ref(); });
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const core::Error& e) {
      const py::int_ code(e.exit_code());
      const py::dict classes = py::reinterpret_borrow<py::dict>(error_classes);
      if (error_classes && classes.contains(code)) {
        PyErr_SetString(classes[code].ptr(), e.what());
      } else {
        PyErr_SetString(PyExc_RuntimeError, e.what());
      }
    }
  });

  m.def("envs", [] {
    py::list rows;
    for (const std::string& id : vecenv::TaskIds()) rows.append(python::SpecDict(vecenv::MakeTask(id)->spec()));
    return rows;
  }, "Every task with its dims, action scale, dt and time limit.");

  py::class_<PyVecEnv>(m, "VecEnv")
      .def(py::init([](const std::string& env_id, int num_envs, int threads, uint64_t seed,
                       std::optional<double> delay, std::optional<double> ctrl_cost_weight,
                       std::optional<std::string> model_file, bool goal_observable,
                       bool dense_reward) {
             return std::make_unique<PyVecEnv>(
                 env_id, num_envs, threads, seed,
                 vecenv::TaskOptions{delay, ctrl_cost_weight, model_file, goal_observable,
                                     dense_reward});
           }),
           py::arg("env_id"), py::arg("num_envs"), py::arg("threads"), py::arg("seed"),
           py::arg("delay") = py::none(), py::arg("ctrl_cost_weight") = py::none(),
           py::arg("model_file") = py::none(), py::arg("goal_observable") = false,
           py::arg("dense_reward") = false)
      .def("reset", &PyVecEnv::Reset, py::arg("seed") = py::none())
      .def("step", &PyVecEnv::Step, py::arg("actions"))
      .def("counters", &PyVecEnv::Counters)
      .def_property_readonly("num_envs", &PyVecEnv::num_envs)
      .def_property_readonly("spec", [](const PyVecEnv& e) { return python::SpecDict(e.spec()); });
  python::BindPolicy(m);
}
