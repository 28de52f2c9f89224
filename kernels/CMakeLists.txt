# pbac::kernels: the fused ensemble MLP, losses, actor heads and optimizers. Depends on core only.
# Scalar reference code (kernels/ref/, always built) is the test oracle; files named *_avx2.cc
# are the only ones compiled with -mavx2 -mfma and are reached through run-time dispatch
# (core::ActiveIsa()).
file(GLOB PBAC_KERNEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc
     ${CMAKE_CURRENT_SOURCE_DIR}/ref/*.cc)
set(PBAC_KERNEL_AVX2_SOURCES)
if(PBAC_ENABLE_AVX2)
  file(GLOB PBAC_KERNEL_AVX2_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/x86/*_avx2.cc)
  pbac_avx2_sources(${PBAC_KERNEL_AVX2_SOURCES})
endif()
add_library(pbac_kernels STATIC ${PBAC_KERNEL_SOURCES} ${PBAC_KERNEL_AVX2_SOURCES})
add_library(pbac::kernels ALIAS pbac_kernels)
target_link_libraries(pbac_kernels PUBLIC pbac::core PRIVATE Eigen3::Eigen)
target_compile_definitions(pbac_kernels PUBLIC $<$<BOOL:${PBAC_ENABLE_AVX2}>:PBAC_HAVE_AVX2=1>)
pbac_set_warnings(pbac_kernels)
