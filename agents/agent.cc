#include "agents/agent.h"

#include <cmath>

#include "core/error.h"

namespace pbac::agents {

std::vector<std::string> NamesOf(std::span<const Metric> metrics) {
  std::vector<std::string> names;
  for (const Metric& m : metrics) names.emplace_back(m.name);
  return names;
}

void RequireFinite(double value, const char* what, int64_t update) {
  if (!std::isfinite(value)) {
    core::Fail(core::ErrorKind::kNumerical, "diverged at gradient step {}: {} = {}", update, what,
               value);
  }
}

void RegisterLearningKeys(core::Settings& s, int* batch_size, double* gamma, double* tau) {
  s.AddInt("training.batch_size", batch_size, "minibatch size").Range(1, 65536);
  s.AddDouble("training.gamma", gamma, "discount").Min(0).Below(1);
  s.AddDouble("training.tau", tau, "Polyak rate of the target networks").Above(0).Max(1);
}

void RegisterNetworkKeys(core::Settings& s, const std::string& prefix, NetworkConfig& network) {
  s.AddInt(prefix + "_hidden_dim", &network.hidden_dim, "hidden width").Range(1, 65536);
  s.AddInt(prefix + "_num_layers", &network.num_layers, "Linear layers").Range(1, 64);
  s.AddEnum(prefix + "_activation", &network.activation,
            {{"crelu", kernels::Activation::kCrelu}, {"relu", kernels::Activation::kRelu}},
            "hidden activation");
  s.AddBool(prefix + "_layer_norm", &network.layer_norm,
            "LayerNorm (no affine) before activations");
}

}  // namespace pbac::agents
