// Row-major single-precision matrix products for the kernels and the benchmarks' GEMM floor.
//
//   // Z[B x W] = X[B x in] · Wᵀ, W stored [W x in] (PyTorch's layout):
//   kernels::Gemm(kernels::Op::kNone, kernels::Op::kTranspose, B, W, in, x, in, w, in, z, W);
//
// Contract:
// - C[m x n] = op(A)[m x k] · op(B)[k x n], C overwritten (never read, so it may hold NaN);
//   op(A) is A ([m x k], leading dimension lda) or Aᵀ (A stored [k x m]); likewise B.
// - Runs on the calling thread only (a pool task), never starts threads of its own.
// - Deterministic: the same inputs give the same bytes on the same machine and ISA, whatever the
//   buffers' alignment and whichever thread calls it. The ISA is core::ActiveIsa()'s (its
//   results differ in the last bits between ISAs).
// - m, n, k >= 0 (k = 0 gives zeros); leading dimensions at least the stored rows' lengths.
//   A failure is a bug and throws core::Error(kInternal).
//
// Implementation: oneDNN's dnnl_sgemm (Debian libdnnl-dev), which JIT-compiles its kernels for
// the CPU at run time; its ISA is capped to core::ActiveIsa() before its first use. It reached
// 85-93 % of the AVX-512 FMA peak on one core at the update's shapes, against 19-48 % for Eigen's
// AVX2 build and 68 % for Eigen's AVX-512 build (docs/performance.md). It allocates one packing
// buffer per call through malloc; the kernels' own buffers are preallocated. Shapes with a
// dimension of at most 8 (the networks' first and last layers) take our own vector loops
// instead (kernels/simd/gemm_small.inc), where oneDNN's per-call set-up dominated.
#pragma once

#include <string>
#include <string_view>

namespace pbac::kernels {

enum class Op { kNone, kTranspose };

void Gemm(Op op_a, Op op_b, int m, int n, int k, const float* a, int lda, const float* b, int ldb,
          float* c, int ldc);
// C[m x n] += op(A)·op(B): as Gemm, but adding to C (which must hold finite values or the sum
// is theirs). The sum of two products over a split inner dimension, e.g. a first layer whose
// input is [state, action] kept in two matrices.
void GemmAccumulate(Op op_a, Op op_b, int m, int n, int k, const float* a, int lda,
                    const float* b, int ldb, float* c, int ldc);

// The instruction set the GEMM's JIT kernels use, e.g. "avx512_core" (machine metadata).
std::string_view GemmIsaName();
// "oneDNN 2.6.3" (run metadata).
std::string_view GemmLibraryVersion();
// The two together, "oneDNN 2.6.3 avx512_core" (run metadata and the machine block).
std::string GemmDescription();
// What decides the kernels' bits on this machine: "avx512, oneDNN 2.6.3 GEMM avx512_core".
// Checkpoints record it; a resume under another one warns that the run is no longer
// bit-identical to an uninterrupted one.
std::string KernelIsaSummary();

}  // namespace pbac::kernels
