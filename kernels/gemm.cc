#include "kernels/gemm.h"

#include <omp.h>

#include <cstdint>
#include <string>

#include <dnnl.h>

#include "core/cpu_features.h"
#include "core/error.h"
#include "core/signals.h"
#include "kernels/internal/gemm_small.h"

namespace pbac::kernels {
namespace {

// Caps oneDNN's JIT to the ISA the rest of the kernels dispatch to, once, before its first
// kernel is generated (oneDNN accepts the cap only then).
void CapGemmIsaOnce() {
  static const bool capped = [] {
    dnnl_cpu_isa_t cap = dnnl_cpu_isa_sse41;
    switch (core::ActiveIsa()) {
      case core::Isa::kAvx512: cap = dnnl_cpu_isa_avx512_core; break;
      case core::Isa::kAvx2Fma: cap = dnnl_cpu_isa_avx2; break;
      case core::Isa::kScalar: cap = dnnl_cpu_isa_sse41; break;
    }
    const dnnl_status_t status = dnnl_set_max_cpu_isa(cap);
    if (status != dnnl_success) {
      core::Fail(core::ErrorKind::kInternal,
                 "oneDNN refused its ISA cap (status {}): a oneDNN kernel ran before pbac's first "
                 "GEMM",
                 static_cast<int>(status));
    }
    return true;
  }();
  (void)capped;
}

// Once per calling thread, before its first oneDNN GEMM:
// - One OpenMP thread. oneDNN's CPU runtime is OpenMP: one OpenMP thread per calling thread
//   keeps each GEMM inside the pool task that calls it (no second thread pool, no
//   oversubscription). The OpenMP thread count is per calling thread, so every pool worker sets
//   it.
// - An alternate signal stack. oneDNN 2.6's no-copy f32 kernels (AVX2 and AVX-512) point the
//   stack pointer at their heap workspace while they run, so a handler entered there (SIGTERM,
//   SIGUSR1: core::SignalWatch) would write its frame over the heap and a later malloc would
//   abort (oneDNN issue #4845, fixed in 3.11.2). SignalWatch's handlers run on this stack
//   instead (tests/kernels/gemm_signal_test.cc).
void PrepareThisThreadForOneDnn() {
  thread_local const bool prepared = [] {
    omp_set_num_threads(1);
    core::UseAlternateSignalStack();
    return true;
  }();
  (void)prepared;
}

// Our loops for shapes with a tiny dimension on the active ISA (kernels/internal/gemm_small.h).
internal::SmallGemmFn SmallGemmOfActiveIsa() {
  switch (core::ActiveIsa()) {
#ifdef PBAC_HAVE_AVX512
    case core::Isa::kAvx512: return &internal::avx512::SmallGemm;
#endif
#ifdef PBAC_HAVE_AVX2
    case core::Isa::kAvx2Fma: return &internal::avx2::SmallGemm;
#endif
    default: return &internal::generic::SmallGemm;
  }
}

}  // namespace

namespace {

void GemmWithBeta(bool accumulate, Op op_a, Op op_b, int m, int n, int k, const float* a, int lda,
                  const float* b, int ldb, float* c, int ldc) {
  if (m <= 0 || n <= 0) return;
  if (k <= 0) {
    if (accumulate) return;
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < n; ++j) c[int64_t{i} * ldc + j] = 0.0f;
    }
    return;
  }
  static const internal::SmallGemmFn small = SmallGemmOfActiveIsa();
  if (small(op_a == Op::kTranspose, op_b == Op::kTranspose, accumulate, m, n, k, a, lda, b, ldb,
            c, ldc)) {
    return;
  }
  CapGemmIsaOnce();
  PrepareThisThreadForOneDnn();
  const dnnl_status_t status =
      dnnl_sgemm(op_a == Op::kTranspose ? 'T' : 'N', op_b == Op::kTranspose ? 'T' : 'N', m, n, k,
                 1.0f, a, lda, b, ldb, accumulate ? 1.0f : 0.0f, c, ldc);
  if (status != dnnl_success) {
    core::Fail(core::ErrorKind::kInternal,
               "dnnl_sgemm failed (status {}) for m={} n={} k={} lda={} ldb={} ldc={}",
               static_cast<int>(status), m, n, k, lda, ldb, ldc);
  }
}

}  // namespace

void Gemm(Op op_a, Op op_b, int m, int n, int k, const float* a, int lda, const float* b, int ldb,
          float* c, int ldc) {
  GemmWithBeta(false, op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc);
}

void GemmAccumulate(Op op_a, Op op_b, int m, int n, int k, const float* a, int lda,
                    const float* b, int ldb, float* c, int ldc) {
  GemmWithBeta(true, op_a, op_b, m, n, k, a, lda, b, ldb, c, ldc);
}

std::string_view GemmIsaName() {
  CapGemmIsaOnce();
  switch (dnnl_get_effective_cpu_isa()) {
    case dnnl_cpu_isa_sse41: return "sse41";
    case dnnl_cpu_isa_avx: return "avx";
    case dnnl_cpu_isa_avx2: return "avx2";
    case dnnl_cpu_isa_avx512_core: return "avx512_core";
    case dnnl_cpu_isa_avx512_core_vnni: return "avx512_core_vnni";
    case dnnl_cpu_isa_avx512_core_bf16: return "avx512_core_bf16";
    default: return "other";
  }
}

std::string_view GemmLibraryVersion() {
  static const std::string version = [] {
    const dnnl_version_t* v = dnnl_version();
    return "oneDNN " + std::to_string(v->major) + "." + std::to_string(v->minor) + "." +
           std::to_string(v->patch);
  }();
  return version;
}

std::string GemmDescription() {
  return std::string(GemmLibraryVersion()) + " " + std::string(GemmIsaName());
}

std::string KernelIsaSummary() {
  return std::string(core::IsaName(core::ActiveIsa())) + ", " + std::string(GemmLibraryVersion()) +
         " GEMM " + std::string(GemmIsaName());
}

}  // namespace pbac::kernels
