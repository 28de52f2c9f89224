// Logging through spdlog: one process-wide logger, configured once by the app.
//
//   core::InitLogging(core::LogLevel::kInfo);
//   core::Log().info("vecenv: {} envs of {}", num_envs, task_id);
//
// Thread-safe (spdlog's multi-threaded sinks). Writes to stderr so stdout stays machine-readable
// (tables, JSON). Nothing is written to files unless the app adds a sink.
#pragma once

#include <string_view>

#include <spdlog/spdlog.h>

namespace pbac::core {

enum class LogLevel { kDebug, kInfo, kWarning, kError, kOff };

// Parses "debug", "info", "warning", "error" or "off"; throws core::Error(kUsage) otherwise.
LogLevel ParseLogLevel(std::string_view text);
// Sets the level of the shared logger (creating it on first use). Call before threads start.
void InitLogging(LogLevel level);
// The shared logger (created at level info on first use if InitLogging was not called).
spdlog::logger& Log();

}  // namespace pbac::core
