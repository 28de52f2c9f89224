#include "kernels/kernel_isas.h"

#include "core/cpu_features.h"
#include "kernels/gemm.h"

namespace pbac::kernels {

std::vector<KernelIsa> KernelIsas() {
  const bool vector = core::ActiveIsa() != core::Isa::kScalar;
  // kScalar runs the generic bodies, which the compiler vectorizes for the baseline ISA.
  const std::string active =
      vector ? std::string(core::IsaName(core::ActiveIsa())) : "generic (x86-64 baseline)";
  return {
      {"ensemble_mlp", active},
      {"gemm", GemmDescription() + ", tiny dimensions " + active},
      {"optimizers", vector ? active : "scalar"},
      // pbac_loss and squashed_gaussian have no ISA variants (their time is in libm's exp, log
      // and tanh): compiled for the baseline x86-64 and run as such under every ISA.
      {"loss_and_heads", "x86-64 baseline"},
  };
}

}  // namespace pbac::kernels
