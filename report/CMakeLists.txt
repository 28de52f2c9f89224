# pbac::report: `pbac report`: run folders read back and checked, grouped, compared (IQM,
# bootstrap intervals, t-tests, probability of improvement, performance profiles) and written as
# Markdown, JSON, CSV and PNG figures. Reads run folders only: no agents, no MuJoCo.
find_package(Boost 1.74 REQUIRED)  # Boost.Math's Student t (header-only)
add_library(pbac_report STATIC statistics.cc run_data.cc diagnostics.cc report.cc)
add_library(pbac::report ALIAS pbac_report)
target_link_libraries(pbac_report PUBLIC pbac::core pbac::plot nlohmann_json::nlohmann_json
                      PRIVATE pbac::train Boost::headers)
pbac_set_warnings(pbac_report)
