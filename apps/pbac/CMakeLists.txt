add_executable(pbac main.cc model_commands.cc report_command.cc sweep_command.cc train_command.cc)
target_link_libraries(pbac PRIVATE pbac::report pbac::run pbac::train pbac::vecenv pbac::core CLI11::CLI11
                      nlohmann_json::nlohmann_json)
pbac_set_warnings(pbac)
