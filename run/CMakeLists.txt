# pbac::run: what a run is around its training loop, and the layer above one run.
#   One run: its configuration and key binding (run_config), its folder and files (run_writer),
#   resume (run_resume), a user model file's record (model_file_record), the whole `pbac train`
#   run with checkpoints, signals and space checks (training_run), a finished run opened for
#   evaluation and export (trained_run).
#   Sweeps over algorithms x tasks x seeds: the grid, each run's state and the manifest, the local
#   and the Slurm executors. Runs are `pbac train` processes.
add_library(pbac_run STATIC run_config.cc run_resume.cc run_writer.cc model_file_record.cc
            training_run.cc trained_run.cc
            sweep_spec.cc sweep_state.cc sweep_local.cc sweep_slurm.cc)
add_library(pbac::run ALIAS pbac_run)
target_link_libraries(pbac_run PUBLIC pbac::train pbac::modelio pbac::provenance pbac::core
                      nlohmann_json::nlohmann_json
                      PRIVATE tomlplusplus::tomlplusplus OpenSSL::Crypto)
pbac_set_warnings(pbac_run)
