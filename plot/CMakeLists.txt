# pbac::plot: PNG figures drawn by matplotlib (plot.h). pbac_plot.py is embedded in the library
# at build time and run by the interpreter, so no path into the source tree is needed at run
# time. Depends on core only.
pbac_embed_text(PBAC_PLOT_SCRIPT_CC pbac::plot::embedded pbac_plot_py
                ${CMAKE_CURRENT_SOURCE_DIR}/pbac_plot.py)
add_library(pbac_plot STATIC plot.cc ${PBAC_PLOT_SCRIPT_CC})
add_library(pbac::plot ALIAS pbac_plot)
target_link_libraries(pbac_plot PUBLIC pbac::core PRIVATE nlohmann_json::nlohmann_json)
pbac_set_warnings(pbac_plot)
