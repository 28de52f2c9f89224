// Reward terms shared by tasks: dm_control's tolerance(), control costs, and the locomotion
// rewards of the paper's dense, sparse and very-sparse variants.
//
//   double centered = (1 + Tolerance(x, 0, 0, /*margin=*/2)) / 2;            // dm_control
//   LocomotionReward r = LocomotionReward::Resolve(request, {.default_ctrl_cost_weight = 1e-3,
//                                                  .verysparse_delay = 1.0});
//   double reward = r.Reward(healthy, x_before, x_after, dt, qvel0, action, act_dim);
#pragma once

#include <string>
#include <string_view>

#include "vecenv/registry.h"

namespace pbac::vecenv {

// dm_control rewards.tolerance sigmoids (../shared/spec/environments.md §8).
enum class Sigmoid { kGaussian, kHyperbolic, kLongTail, kReciprocal, kCosine, kLinear, kQuadratic,
                     kTanhSquared };

// 1 inside [lo, hi] (inclusive); outside, 0 when margin == 0, else sigmoid(d) with
// d = distance to the nearer bound / margin, sigmoid(0) = 1 and sigmoid(1) = value_at_margin.
// Preconditions (checked with PBAC_DCHECK): lo <= hi, margin >= 0, value_at_margin in the
// sigmoid's allowed range.
double Tolerance(double x, double lo, double hi, double margin = 0.0,
                 Sigmoid sigmoid = Sigmoid::kGaussian, double value_at_margin = 0.1);

// Σ a_i² over n values.
double SumOfSquares(const float* a, int n);

// Reward of a Gymnasium locomotion task (Hopper, Walker2d, ...) in one of the paper's variants:
// - dense:      healthy_reward·1[healthy] + forward_weight·(x_after − x_before)/dt − w·Σ a²
// - position delay (the authors' PositionDelayWrapper, §7.1), which replaces the reward entirely:
//               1[qpos[0] ≥ c]·qvel[0] − w·Σ a²
//   "sparse" is c = 0, "verysparse" is the task's paper delay; TaskOptions.delay overrides c and,
//   on a dense task, switches it to the position-delay reward (as ObjectRL does).
// w defaults to the env's own Gymnasium control-cost weight (project decision, §7.2) and
// TaskOptions.ctrl_cost_weight overrides it in every variant.
struct LocomotionReward {
  struct Defaults {
    double default_ctrl_cost_weight = 0.0;
    double verysparse_delay = 0.0;
    double healthy_reward = 1.0;
    double forward_weight = 1.0;
  };

  bool position_delay = false;
  double delay = 0.0;
  double ctrl_cost_weight = 0.0;
  double healthy_reward = 1.0;
  double forward_weight = 1.0;

  // Throws core::Error(kUsage) for an unknown variant or a non-finite / negative option.
  static LocomotionReward Resolve(const TaskRequest& request, const Defaults& defaults);
  // "dense healthy=1 forward=1 w=0.001" or "position-delay c=1 w=0.001"
  std::string Describe() const;

  // `action` is what the control cost is charged on (n values).
  double Reward(bool healthy, double x_before, double x_after, double dt, double qpos0,
                double qvel0, const float* action, int n) const {
    const double ctrl_cost = ctrl_cost_weight * SumOfSquares(action, n);
    if (position_delay) return (qpos0 >= delay ? qvel0 : 0.0) - ctrl_cost;
    return (healthy ? healthy_reward : 0.0) + forward_weight * (x_after - x_before) / dt - ctrl_cost;
  }
};

}  // namespace pbac::vecenv
