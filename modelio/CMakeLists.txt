# pbac::modelio: an agent's networks as safetensors files (export / import for PyTorch and the
# other tools), and the strict safetensors reader and writer under it.
add_library(pbac_modelio STATIC safetensors_file.cc agent_export.cc)
add_library(pbac::modelio ALIAS pbac_modelio)
target_link_libraries(pbac_modelio PUBLIC pbac::agents pbac::core nlohmann_json::nlohmann_json)
pbac_set_warnings(pbac_modelio)
