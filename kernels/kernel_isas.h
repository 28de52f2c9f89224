// Which instruction set each kernel family runs with in this process, for run metadata and the
// benchmarks' machine block:
//
//   for (const kernels::KernelIsa& k : kernels::KernelIsas()) fmt::print("{}: {}\n", k.family, k.isa);
#pragma once

#include <string>
#include <vector>

namespace pbac::kernels {

struct KernelIsa {
  std::string family;  // "ensemble_mlp", "gemm", "optimizers", "loss_and_heads"
  std::string isa;     // e.g. "avx512", "oneDNN 2.6.3 avx512_core, tiny dimensions avx512"
};

std::vector<KernelIsa> KernelIsas();

}  // namespace pbac::kernels
