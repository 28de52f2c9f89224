# pbac::kernels: the fused ensemble MLP, losses, actor heads, optimizers and the GEMM they share.
# Depends on core only. Scalar reference code (kernels/ref/, always built) is the test oracle.
# The fast bodies are simd/*.inc, written over a Simd vocabulary and compiled once per ISA:
# x86/*_avx2.cc and x86/*_avx512.cc (the only files compiled with those ISAs' flags) and
# generic/*_generic.cc (baseline flags, -fopenmp-simd: the kScalar path, any architecture),
# reached through run-time dispatch (core::ActiveIsa()).
file(GLOB PBAC_KERNEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc
     ${CMAKE_CURRENT_SOURCE_DIR}/ref/*.cc ${CMAKE_CURRENT_SOURCE_DIR}/generic/*.cc)
# OpenMP's simd pragmas only (no runtime) for the generic bodies.
file(GLOB PBAC_KERNEL_GENERIC_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/generic/*.cc)
set_source_files_properties(${PBAC_KERNEL_GENERIC_SOURCES} PROPERTIES COMPILE_OPTIONS "-fopenmp-simd")
set(PBAC_KERNEL_AVX2_SOURCES)
set(PBAC_KERNEL_AVX512_SOURCES)
if(PBAC_ENABLE_AVX2)
  file(GLOB PBAC_KERNEL_AVX2_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/x86/*_avx2.cc)
  pbac_avx2_sources(${PBAC_KERNEL_AVX2_SOURCES})
endif()
if(PBAC_ENABLE_AVX512)
  file(GLOB PBAC_KERNEL_AVX512_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/x86/*_avx512.cc)
  pbac_avx512_sources(${PBAC_KERNEL_AVX512_SOURCES})
endif()
add_library(pbac_kernels STATIC ${PBAC_KERNEL_SOURCES} ${PBAC_KERNEL_AVX2_SOURCES}
            ${PBAC_KERNEL_AVX512_SOURCES})
add_library(pbac::kernels ALIAS pbac_kernels)
# oneDNN: the GEMM (kernels/gemm.h); OpenMP: oneDNN's CPU runtime, held to one thread per caller.
target_link_libraries(pbac_kernels PUBLIC pbac::core PRIVATE DNNL::dnnl OpenMP::OpenMP_CXX)
pbac_set_warnings(pbac_kernels)
