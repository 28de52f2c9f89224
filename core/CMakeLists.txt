# pbac::core: errors, RNG streams, the thread pool, CPU features, logging, config helpers.
# No MuJoCo here; TBB stays PRIVATE behind core/parallel.h.
add_library(pbac_core STATIC
  cpu_features.cc
  error.cc
  log.cc
  parallel.cc
  rng.cc
  strings.cc)
add_library(pbac::core ALIAS pbac_core)
target_include_directories(pbac_core PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(pbac_core SYSTEM PRIVATE ${RANDOM123_INCLUDE_DIR})
target_link_libraries(pbac_core PUBLIC spdlog::spdlog fmt::fmt PRIVATE TBB::tbb)
pbac_set_warnings(pbac_core)
