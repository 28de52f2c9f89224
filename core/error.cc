#include "core/error.h"

#include <cerrno>

namespace pbac::core {

std::string_view ErrorKindName(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::kUsage: return "usage error";
    case ErrorKind::kInputData: return "input data error";
    case ErrorKind::kIo: return "I/O error";
    case ErrorKind::kNumerical: return "numerical error";
    case ErrorKind::kInternal: return "internal error";
  }
  return "error";
}

Error::Error(ErrorKind kind, const std::string& message)
    : std::runtime_error(message), kind_(kind), message_(message) {}

Error& Error::AddContext(std::string_view context) {
  message_ = fmt::format("{}: {}", context, message_);
  return *this;
}

namespace internal {
void CheckFailed(const char* file, int line, const char* condition, const std::string& message) {
  throw Error(ErrorKind::kInternal,
              fmt::format("{}:{}: check failed: {}: {}", file, line, condition, message));
}
}  // namespace internal

bool IsOutOfSpace(int errno_value) {
  return errno_value == ENOSPC || errno_value == EFBIG || errno_value == EDQUOT;
}

}  // namespace pbac::core
