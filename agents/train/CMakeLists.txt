# pbac::train: the training loop (VecEnv + replay + agent + evaluation). The one place where
# agents and vecenv meet.
add_library(pbac_train STATIC trainer.cc exploration_diagnostics.cc run_writer.cc run_config.cc statistics.cc
            safetensors.cc safetensors_file.cc provenance.cc run_resume.cc model_file_record.cc
            trained_run.cc)
add_library(pbac::train ALIAS pbac_train)
target_link_libraries(pbac_train PUBLIC pbac::agents pbac::vecenv pbac::core nlohmann_json::nlohmann_json
                      PRIVATE OpenSSL::Crypto)
pbac_set_warnings(pbac_train)
# Provenance (provenance.cc) names the build: type, flags.
string(TOUPPER "${CMAKE_BUILD_TYPE}" _pbac_build_type_upper)
string(STRIP "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_pbac_build_type_upper}}" _pbac_cxx_flags)
set(_pbac_build_flags "${_pbac_cxx_flags} PBAC_ENABLE_AVX2=${PBAC_ENABLE_AVX2} PBAC_ENABLE_AVX512=${PBAC_ENABLE_AVX512} PBAC_NATIVE=${PBAC_NATIVE}")
if(PBAC_SANITIZE)
  string(APPEND _pbac_build_flags " PBAC_SANITIZE=${PBAC_SANITIZE}")
endif()
set_source_files_properties(provenance.cc PROPERTIES COMPILE_DEFINITIONS
  "PBAC_BUILD_TYPE=\"${CMAKE_BUILD_TYPE}\";PBAC_BUILD_FLAGS=\"${_pbac_build_flags}\"")
# ... and the git commit it was built from (cmake/GitInfo.cmake, at every build).
add_custom_target(pbac_git_info
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/git_info.h
          -P ${PROJECT_SOURCE_DIR}/cmake/GitInfo.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/git_info.h
  COMMENT "git commit of the source tree")
add_dependencies(pbac_train pbac_git_info)
target_include_directories(pbac_train PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
