pbac_add_test(kernels_ensemble_mlp_test SRCS ensemble_mlp_test.cc DEPS pbac::kernels LABELS kernels)
# The same suite on the scalar fallback (what a CPU without AVX2+FMA runs).
add_test(NAME kernels_ensemble_mlp_test_scalar COMMAND kernels_ensemble_mlp_test)
set_tests_properties(kernels_ensemble_mlp_test_scalar PROPERTIES ENVIRONMENT PBAC_ISA=scalar
                     LABELS kernels TIMEOUT 300)
