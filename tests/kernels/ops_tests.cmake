# Element-wise kernels: PBAC critic loss, squashed-Gaussian heads and α loss, optimizers.
pbac_add_test(kernels_pbac_loss_test SRCS pbac_loss_test.cc DEPS pbac::kernels LABELS kernels)
pbac_add_test(kernels_squashed_gaussian_test SRCS squashed_gaussian_test.cc DEPS pbac::kernels
              LABELS kernels)
pbac_add_test(kernels_optimizers_test SRCS optimizers_test.cc DEPS pbac::kernels LABELS kernels)
# The GEMM behind the fast kernels (oneDNN, and our loops for tiny dimensions).
pbac_add_test(kernels_gemm_test SRCS gemm_test.cc DEPS pbac::kernels LABELS kernels)
# The GEMM while signals arrive (oneDNN's kernels move the stack pointer into the heap).
pbac_add_test(kernels_gemm_signal_test SRCS gemm_signal_test.cc DEPS pbac::kernels LABELS kernels)
