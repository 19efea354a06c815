#include "core/common/error.h"

namespace dismantle {

const char* ErrorCodeName(ErrorCode code) {
  switch (code) {
    case ErrorCode::kInvalidArgument: return "invalid_argument";
    case ErrorCode::kNotFound: return "not_found";
    case ErrorCode::kAlreadyExists: return "already_exists";
    case ErrorCode::kFailedPrecondition: return "failed_precondition";
    case ErrorCode::kResourceExhausted: return "resource_exhausted";
    case ErrorCode::kCancelled: return "cancelled";
    case ErrorCode::kDeadlineExceeded: return "deadline_exceeded";
    case ErrorCode::kUnimplemented: return "unimplemented";
    case ErrorCode::kInternal: return "internal";
    case ErrorCode::kUnavailable: return "unavailable";
    case ErrorCode::kInsufficientStorage: return "insufficient_storage";
  }
  return "unknown";
}

std::string Error::ToString() const {
  std::string out = message;
  for (const FieldViolation& v : violations) {
    // FailField's message already is its single violation.
    if (violations.size() == 1 && message == v.pointer + ": " + v.detail) continue;
    if (!out.empty()) out.push_back('\n');
    out.append("  ");
    out.append(v.pointer.empty() ? std::string("/") : v.pointer);
    out.append(": ");
    out.append(v.detail);
  }
  return out;
}

}  // namespace dismantle
