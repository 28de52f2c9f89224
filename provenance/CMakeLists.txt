# pbac::provenance: what produced a result (versions, build, machine, ISAs, git commit), for
# run folders and benchmark outputs alike. A leaf over core, kernels and vecenv.
add_library(pbac_provenance STATIC provenance.cc)
add_library(pbac::provenance ALIAS pbac_provenance)
target_link_libraries(pbac_provenance PUBLIC pbac::kernels pbac::vecenv pbac::core nlohmann_json::nlohmann_json)
pbac_set_warnings(pbac_provenance)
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
add_dependencies(pbac_provenance pbac_git_info)
target_include_directories(pbac_provenance PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
