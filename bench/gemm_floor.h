// The GEMM-only floor: exactly the matrix products of an ensemble network's forward and
// backward passes through the fastest GEMM the build has (kernels::Gemm, oneDNN's JIT for the
// active ISA), with nothing else (no bias, norm, activation, loss, optimizer). Benchmarks time it
// beside the real kernels on the same shapes and pool, in the same run.
#pragma once

#include <memory>

#include "core/parallel.h"
#include "kernels/ensemble_mlp.h"

namespace pbac::bench {

class GemmFloor {
 public:
  GemmFloor(const kernels::EnsembleMlpShape& shape, int batch_size);
  ~GemmFloor();
  // Each call is split like the kernels: members for ensembles, 4 row tiles for one network.
  void Forward(core::ThreadPool& pool);
  // dW of every layer and dX of every layer but the first.
  void BackwardParams(core::ThreadPool& pool);
  // dX of every layer, the first restricted to its last `input_cols` columns (the action).
  void BackwardToInput(core::ThreadPool& pool, int input_cols);
  // GEMM flops of the three passes.
  double ForwardFlops() const;
  double BackwardParamsFlops() const;
  double BackwardToInputFlops(int input_cols) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pbac::bench
