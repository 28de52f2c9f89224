# The progress display (apps/pbac/progress.h): a library of its own for tests/apps.
add_library(pbac_progress STATIC progress.cc)
target_link_libraries(pbac_progress PUBLIC pbac::train pbac::core)
pbac_set_warnings(pbac_progress)

add_executable(pbac main.cc eval_actions.cc model_commands.cc render_command.cc report_command.cc
               sweep_command.cc train_command.cc train_help.cc training_video.cc)
target_link_libraries(pbac PRIVATE pbac_progress pbac::render pbac::report pbac::run pbac::train pbac::vecenv pbac::core CLI11::CLI11
                      nlohmann_json::nlohmann_json)
pbac_set_warnings(pbac)
