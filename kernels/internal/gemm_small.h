// Private to kernels/: kernels::Gemm's own loops for shapes with a tiny dimension
// (kernels/simd/gemm_small.inc, compiled per ISA). Each returns false, touching nothing, for a
// shape it does not handle; kernels/gemm.cc then calls oneDNN. `accumulate`: C += op(A)·op(B)
// (GemmAccumulate) instead of C = op(A)·op(B).
#pragma once

namespace pbac::kernels::internal {

using SmallGemmFn = bool (*)(bool trans_a, bool trans_b, bool accumulate, int m, int n, int k, const float* a,
                             int lda, const float* b, int ldb, float* c, int ldc);

namespace generic {
bool SmallGemm(bool trans_a, bool trans_b, bool accumulate, int m, int n, int k, const float* a, int lda,
               const float* b, int ldb, float* c, int ldc);
}
#ifdef PBAC_HAVE_AVX2
namespace avx2 {
bool SmallGemm(bool trans_a, bool trans_b, bool accumulate, int m, int n, int k, const float* a, int lda,
               const float* b, int ldb, float* c, int ldc);
}
#endif
#ifdef PBAC_HAVE_AVX512
namespace avx512 {
bool SmallGemm(bool trans_a, bool trans_b, bool accumulate, int m, int n, int k, const float* a, int lda,
               const float* b, int ldb, float* c, int ldc);
}
#endif

}  // namespace pbac::kernels::internal
