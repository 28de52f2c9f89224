// Helpers for the Validate() methods of plain config structs.
//
//   struct VecEnvConfig {
//     int num_envs = 1;
//     void Validate() const { core::RequireConfig(num_envs >= 1, "num_envs", num_envs, ">= 1"); }
//   };
//
// Convention: every component takes its own config struct (plain data with defaults) and calls
// Validate() in its factory, so a bad value stops before any work. The message names the key,
// the value and what is allowed: "num_envs = 0: expected >= 1" (exit code 2).
#pragma once

#include <string_view>

#include <fmt/format.h>

#include "core/error.h"

namespace pbac::core {

template <typename T>
void RequireConfig(bool ok, std::string_view key, const T& value, std::string_view expected) {
  if (!ok) Fail(ErrorKind::kUsage, "{} = {}: expected {}", key, value, expected);
}

}  // namespace pbac::core
