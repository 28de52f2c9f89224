pbac_add_test(kernels_ensemble_mlp_test SRCS ensemble_mlp_test.cc DEPS pbac::kernels LABELS kernels)
