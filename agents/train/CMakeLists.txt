# pbac::train: the training loop (VecEnv + replay + agent + evaluation, the exploration
# diagnostics, the statistics of an evaluation). The one place where agents and vecenv meet.
add_library(pbac_train STATIC trainer.cc exploration_diagnostics.cc statistics.cc)
add_library(pbac::train ALIAS pbac_train)
target_link_libraries(pbac_train PUBLIC pbac::agents pbac::vecenv pbac::core nlohmann_json::nlohmann_json)
pbac_set_warnings(pbac_train)
