#include "vecenv/reward_terms.h"

#include <cmath>
#include <numbers>

#include <fmt/format.h>

#include "core/config.h"
#include "core/error.h"

namespace pbac::vecenv {

namespace {

// s(d) with s(0) = 1 and s(1) = v.
double SigmoidValue(double d, Sigmoid sigmoid, double v) {
  switch (sigmoid) {
    case Sigmoid::kGaussian: {
      const double k = std::sqrt(-2.0 * std::log(v));
      return std::exp(-0.5 * (d * k) * (d * k));
    }
    case Sigmoid::kHyperbolic: return 1.0 / std::cosh(d * std::acosh(1.0 / v));
    case Sigmoid::kLongTail: {
      const double k = std::sqrt(1.0 / v - 1.0);
      return 1.0 / ((d * k) * (d * k) + 1.0);
    }
    case Sigmoid::kReciprocal: return 1.0 / (std::abs(d) * (1.0 / v - 1.0) + 1.0);
    case Sigmoid::kCosine: {
      const double dk = d * std::acos(2.0 * v - 1.0) / std::numbers::pi;
      return std::abs(dk) < 1.0 ? (1.0 + std::cos(std::numbers::pi * dk)) / 2.0 : 0.0;
    }
    case Sigmoid::kLinear: {
      const double dk = d * (1.0 - v);
      return std::abs(dk) < 1.0 ? 1.0 - dk : 0.0;
    }
    case Sigmoid::kQuadratic: {
      const double dk = d * std::sqrt(1.0 - v);
      return std::abs(dk) < 1.0 ? 1.0 - dk * dk : 0.0;
    }
    case Sigmoid::kTanhSquared: {
      const double t = std::tanh(d * std::atanh(std::sqrt(1.0 - v)));
      return 1.0 - t * t;
    }
  }
  return 0.0;
}

[[maybe_unused]] bool AllowsZeroAtMargin(Sigmoid sigmoid) {
  return sigmoid == Sigmoid::kCosine || sigmoid == Sigmoid::kLinear ||
         sigmoid == Sigmoid::kQuadratic;
}

}  // namespace

double Tolerance(double x, double lo, double hi, double margin, Sigmoid sigmoid,
                 double value_at_margin) {
  PBAC_DCHECK(lo <= hi, "tolerance bounds [{}, {}]", lo, hi);
  PBAC_DCHECK(margin >= 0.0, "tolerance margin {}", margin);
  PBAC_DCHECK(value_at_margin < 1.0 &&
                  (value_at_margin > 0.0 || (value_at_margin == 0.0 && AllowsZeroAtMargin(sigmoid))),
              "value_at_margin {}", value_at_margin);
  const bool in_bounds = lo <= x && x <= hi;
  if (in_bounds) return 1.0;
  if (margin == 0.0) return 0.0;
  const double d = (x < lo ? lo - x : x - hi) / margin;
  return SigmoidValue(d, sigmoid, value_at_margin);
}

double SumOfSquares(const float* a, int n) {
  double sum = 0.0;
  for (int i = 0; i < n; ++i) sum += static_cast<double>(a[i]) * a[i];
  return sum;
}

LocomotionReward LocomotionReward::Resolve(const TaskRequest& request, const Defaults& defaults) {
  LocomotionReward r;
  r.healthy_reward = defaults.healthy_reward;
  r.forward_weight = defaults.forward_weight;
  r.ctrl_cost_weight = defaults.default_ctrl_cost_weight;
  if (request.variant == "sparse") {
    r.position_delay = true;
    r.delay = 0.0;
  } else if (request.variant == "verysparse") {
    r.position_delay = true;
    r.delay = defaults.verysparse_delay;
  } else if (request.variant != "dense") {
    core::Fail(core::ErrorKind::kInternal, "task {}: unknown locomotion variant '{}'", request.id,
               request.variant);
  }
  RequireNoMetaWorldOptions(request);
  const TaskOptions& options = request.options;
  if (options.delay) {
    core::RequireConfig(std::isfinite(*options.delay), "env.delay", *options.delay,
                        "a finite position threshold in metres");
    r.position_delay = true;
    r.delay = *options.delay;
  }
  if (options.ctrl_cost_weight) {
    const double w = *options.ctrl_cost_weight;
    core::RequireConfig(std::isfinite(w) && w >= 0.0, "env.ctrl_cost_weight", w,
                        "a finite value >= 0");
    r.ctrl_cost_weight = w;
  }
  return r;
}

std::string LocomotionReward::Describe() const {
  if (position_delay) return fmt::format("position-delay c={:g} w={:g}", delay, ctrl_cost_weight);
  return fmt::format("dense healthy={:g} forward={:g} w={:g}", healthy_reward, forward_weight,
                     ctrl_cost_weight);
}

}  // namespace pbac::vecenv
