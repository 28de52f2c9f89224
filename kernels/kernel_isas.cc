#include "kernels/kernel_isas.h"

#include "core/cpu_features.h"
#include "kernels/gemm.h"

namespace pbac::kernels {

std::vector<KernelIsa> KernelIsas() {
  const std::string active(core::IsaName(core::ActiveIsa()));
  const bool vector = core::ActiveIsa() != core::Isa::kScalar;
  return {
      {"ensemble_mlp", vector ? active : "scalar reference"},
      {"gemm", std::string(GemmLibraryVersion()) + " " + std::string(GemmIsaName()) +
                   (vector ? ", tiny dimensions " + active : "")},
      {"optimizers", active},
      // pbac_loss and squashed_gaussian have no ISA variants (their time is in libm's exp, log
      // and tanh): compiled for the baseline x86-64 and run as such under every ISA.
      {"loss_and_heads", "x86-64 baseline"},
  };
}

}  // namespace pbac::kernels
