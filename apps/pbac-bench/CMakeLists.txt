add_executable(pbac-bench main.cc measure_train.cc report.cc suggest.cc)
target_link_libraries(pbac-bench PRIVATE pbac::bench pbac::train pbac::vecenv pbac::plot pbac::core
                      CLI11::CLI11 nlohmann_json::nlohmann_json)
pbac_set_warnings(pbac-bench)
