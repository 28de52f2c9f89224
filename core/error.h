// Errors and invariant checks.
//
//   throw core::Error(core::ErrorKind::kUsage, "--num-envs is 0; expected an integer >= 1");
//   PBAC_CHECK(rows == num_envs, "action batch has {} rows, expected {}", rows, num_envs);
//
// Contract: setup code (factories, config validation, model loading) reports problems by throwing
// core::Error, whose kind maps one-to-one onto the process exit codes of
// ../shared/spec/ecosystem.md §3.2. Context is added on the way up with Error::AddContext, so the
// final one-line message reads "outer: inner: what went wrong". Hot paths (env step, kernels) do
// not throw for data problems; they report them as data (flags, counters).
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

#include <fmt/format.h>

namespace pbac::core {

// Error classes, each with its own process exit code.
enum class ErrorKind : int {
  kUsage = 2,       // bad command line, config key, type or range
  kInputData = 3,   // a model or checkpoint file that cannot be used
  kIo = 4,          // I/O failure, disk full, out of memory
  kNumerical = 5,   // non-finite values, divergence
  kInternal = 70,   // broken invariant, MuJoCo fatal error
};

// The exit code a process should return for an error of this kind.
constexpr int ExitCode(ErrorKind kind) { return static_cast<int>(kind); }

// True for the errno values of a write that ran out of room: ENOSPC, EFBIG (a file-size limit,
// `ulimit -f`) and EDQUOT. Writers report these as "no space left" (kIo).
bool IsOutOfSpace(int errno_value);
std::string_view ErrorKindName(ErrorKind kind);

class Error : public std::runtime_error {
 public:
  Error(ErrorKind kind, const std::string& message);

  ErrorKind kind() const noexcept { return kind_; }
  int exit_code() const noexcept { return ExitCode(kind_); }

  // Prefixes "context: " to the message (outermost context ends up first).
  Error& AddContext(std::string_view context);
  const char* what() const noexcept override { return message_.c_str(); }

 private:
  ErrorKind kind_;
  std::string message_;
};

// Throws Error(kind, fmt::format(...)).
template <typename... Args>
[[noreturn]] void Fail(ErrorKind kind, fmt::format_string<Args...> format, Args&&... args) {
  throw Error(kind, fmt::format(format, std::forward<Args>(args)...));
}

namespace internal {
[[noreturn]] void CheckFailed(const char* file, int line, const char* condition,
                              const std::string& message);
}  // namespace internal

}  // namespace pbac::core

// Invariant check, always on: throws core::Error(kInternal) naming the file, line, condition and
// a formatted message. For conditions that indicate a bug, not bad user input.
#define PBAC_CHECK(condition, ...)                                                        \
  do {                                                                                    \
    if (!(condition)) [[unlikely]] {                                                      \
      ::pbac::core::internal::CheckFailed(__FILE__, __LINE__, #condition,                 \
                                          ::fmt::format(__VA_ARGS__));                    \
    }                                                                                     \
  } while (false)

// Debug-only check (compiled out with NDEBUG): for preconditions on hot paths.
#ifdef NDEBUG
#define PBAC_DCHECK(condition, ...) \
  do {                              \
  } while (false)
#else
#define PBAC_DCHECK(condition, ...) PBAC_CHECK(condition, __VA_ARGS__)
#endif
