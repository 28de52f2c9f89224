# pbac::run: the layer above one training run: sweeps over algorithms x tasks x seeds (the grid,
# each run's state and the manifest, the local and the Slurm executors). Runs are `pbac train`
# processes.
add_library(pbac_run STATIC sweep_spec.cc sweep_state.cc sweep_local.cc sweep_slurm.cc)
add_library(pbac::run ALIAS pbac_run)
target_link_libraries(pbac_run PUBLIC pbac::train pbac::core nlohmann_json::nlohmann_json
                      PRIVATE tomlplusplus::tomlplusplus)
pbac_set_warnings(pbac_run)
