# pbac::core: errors, RNG streams, the thread pool, CPU features, logging, config helpers, the
# strict settings layer and the checkpoint container. No MuJoCo here. PRIVATE: TBB (behind
# core/parallel.h), toml++ (behind core/settings.h, whose ToJson() returns nlohmann::json, so that
# one is PUBLIC) and zlib (CRC-32 in core/checkpoint_file.cc).
add_library(pbac_core STATIC
  checkpoint_file.cc
  checkpoint_store.cc
  cpu_features.cc
  dir_lock.cc
  paths.cc
  error.cc
  log.cc
  parallel.cc
  rng.cc
  settings.cc
  signals.cc
  strings.cc)
add_library(pbac::core ALIAS pbac_core)
target_include_directories(pbac_core PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(pbac_core SYSTEM PRIVATE ${RANDOM123_INCLUDE_DIR})
target_link_libraries(pbac_core PUBLIC spdlog::spdlog fmt::fmt nlohmann_json::nlohmann_json
                      PRIVATE TBB::tbb tomlplusplus::tomlplusplus ZLIB::ZLIB)
pbac_set_warnings(pbac_core)
