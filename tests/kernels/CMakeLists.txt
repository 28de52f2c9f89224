# Kernel tests: every fast path against kernels/ref, gradients against finite differences.
file(GLOB PBAC_KERNEL_TEST_LISTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(list ${PBAC_KERNEL_TEST_LISTS})
  include(${list})
endforeach()
# Every kernel suite again on each ISA (the plain run above takes the best this CPU has):
# <test>_scalar, <test>_avx2, <test>_avx512, skipped where the CPU lacks the ISA.
foreach(test kernels_ensemble_mlp_test kernels_gemm_test kernels_gemm_signal_test kernels_pbac_loss_test
        kernels_squashed_gaussian_test
        kernels_optimizers_test)
  foreach(isa scalar avx2 avx512)
    add_test(NAME ${test}_${isa}
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_on_isa.sh ${isa} $<TARGET_FILE:${test}>)
    set_tests_properties(${test}_${isa} PROPERTIES LABELS kernels TIMEOUT 300
                         SKIP_RETURN_CODE 77)
  endforeach()
endforeach()
