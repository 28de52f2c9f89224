// pbac._pbac.Policy: the evaluation actions of a trained run, through the same C++ agent and
// calls as `pbac eval` (run::LoadTrainedRun, run::EvalActions), with the GIL released.
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "run/model_file_record.h"
#include "run/trained_run.h"
#include "core/error.h"
#include "core/parallel.h"
#include "python/bindings.h"

namespace py = pybind11;

namespace pbac::python {
namespace {

namespace fs = std::filesystem;

class PyPolicy {
 public:
  // `path`: a run folder, its final_model.safetensors or one of its checkpoints.
  PyPolicy(const std::string& path, const std::string& checkpoint, int threads,
           bool allow_changed_model) {
    fs::path run_dir = path, chosen = checkpoint;
    if (fs::is_regular_file(path)) {
      const fs::path file = fs::absolute(path);
      run_dir = file.parent_path();
      if (run_dir.filename() == "checkpoints") run_dir = run_dir.parent_path();
      if (file.filename() != "final_model.safetensors") chosen = file;
    }
    run_ = run::LoadRunConfig(run_dir);
    run::RequireUnchangedModelFile(run_dir, "pbac.load_policy", allow_changed_model);
    core::ThreadPool::RequireValidThreadCount("threads", threads);
    source_ = run::ChooseModel(run_dir, chosen.string());
    pool_ = std::make_unique<core::ThreadPool>(threads);
    trainer_ = run::LoadTrainedRun(run_dir, run_, source_);
    const agents::ExportLayout layout = trainer_->agent().Export();
    obs_dim_ = layout.obs_dim;
    act_dim_ = layout.act_dim;
  }

  py::array_t<float> Act(const py::array& obs_in) {
    const bool single = obs_in.ndim() == 1;
    if (!(obs_in.ndim() == 2 || single) || obs_in.shape(obs_in.ndim() - 1) != obs_dim_) {
      core::Fail(core::ErrorKind::kUsage, "{} policy: observations of {} dimension(s) with {} "
                 "values in the last; expected [batch, {}] or [{}]", run_.env_name, obs_in.ndim(),
                 obs_in.ndim() > 0 ? obs_in.shape(obs_in.ndim() - 1) : 0, obs_dim_, obs_dim_);
    }
    const auto obs = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(obs_in);
    if (!obs) core::Fail(core::ErrorKind::kUsage, "{} policy: observations are not numbers", run_.env_name);
    const int64_t rows = single ? 1 : obs.shape(0);
    py::array_t<float> actions(single ? std::vector<py::ssize_t>{act_dim_}
                                      : std::vector<py::ssize_t>{rows, act_dim_});
    {
      py::gil_scoped_release release;
      run::EvalActions(trainer_->agent(), *pool_, {obs.data(), rows, obs_dim_},
                         run_.trainer.eval_episodes, {actions.mutable_data(), rows, act_dim_});
    }
    return actions;
  }

  int obs_dim() const { return obs_dim_; }
  int act_dim() const { return act_dim_; }
  const run::RunConfig& run() const { return run_; }
  const run::ModelSource& source() const { return source_; }

 private:
  run::RunConfig run_;
  run::ModelSource source_;
  std::unique_ptr<core::ThreadPool> pool_;
  std::unique_ptr<train::Trainer> trainer_;
  int obs_dim_ = 0, act_dim_ = 0;
};

}  // namespace

void BindPolicy(py::module_& m) {
  py::class_<PyPolicy>(m, "Policy")
      .def(py::init<const std::string&, const std::string&, int, bool>(), py::arg("path"),
           py::arg("checkpoint") = "", py::arg("threads") = 1, py::arg("allow_changed_model") = false)
      .def("__call__", &PyPolicy::Act, py::arg("obs"))
      .def_property_readonly("obs_dim", &PyPolicy::obs_dim)
      .def_property_readonly("act_dim", &PyPolicy::act_dim)
      .def_property_readonly("env", [](const PyPolicy& p) { return p.run().env_name; })
      .def_property_readonly("algorithm", [](const PyPolicy& p) { return p.run().model_name; })
      .def_property_readonly("model", [](const PyPolicy& p) { return p.source().path.string(); })
      .def_property_readonly("skipped_checkpoints", [](const PyPolicy& p) { return p.source().skipped; });
}

}  // namespace pbac::python
