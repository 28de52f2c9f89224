# Element-wise kernels: PBAC critic loss, squashed-Gaussian heads and α loss, optimizers.
pbac_add_test(kernels_pbac_loss_test SRCS pbac_loss_test.cc DEPS pbac::kernels LABELS kernels)
pbac_add_test(kernels_squashed_gaussian_test SRCS squashed_gaussian_test.cc DEPS pbac::kernels
              LABELS kernels)
pbac_add_test(kernels_optimizers_test SRCS optimizers_test.cc DEPS pbac::kernels LABELS kernels)
# The optimizer suite again with dispatch capped to the scalar path.
add_test(NAME kernels_optimizers_test_scalar COMMAND kernels_optimizers_test)
set_tests_properties(kernels_optimizers_test_scalar PROPERTIES ENVIRONMENT PBAC_ISA=scalar
                     LABELS kernels TIMEOUT 300)
