#pragma once
// Error vocabulary shared by every module: expected failures are values, never exceptions.
// This header stays C++17-clean because the Simbody library (C++17) includes it.

#include <string>
#include <utility>
#include <vector>

#include <tl/expected.hpp>

namespace dismantle {

/// Error categories, a subset of the gRPC/Abseil canonical codes.
enum class ErrorCode {
  kInvalidArgument,
  kNotFound,
  kAlreadyExists,
  kFailedPrecondition,
  kResourceExhausted,
  kCancelled,
  kDeadlineExceeded,
  kUnimplemented,
  kInternal,
  kUnavailable,
  kInsufficientStorage,  ///< the disk (or the database's size limit) has no room for a write
};

/// Returns a stable lower-case name for `code` ("invalid_argument", ...).
const char* ErrorCodeName(ErrorCode code);

/// One bad field of an input, named by RFC 6901 JSON pointer ("/bodies/3/shape/size/1").
struct FieldViolation {
  std::string pointer;
  std::string detail;
};

/// An expected failure: a code, a human-readable message and, for invalid input, the fields.
struct Error {
  ErrorCode code = ErrorCode::kInternal;
  std::string message;
  std::vector<FieldViolation> violations;

  /// Renders the error as one or more lines, the violations as "pointer: detail".
  std::string ToString() const;
};

/// Result of an operation that can fail in an expected way.
template <class T>
using Result = tl::expected<T, Error>;

/// Builds an unexpected Error value; `return Fail(ErrorCode::kNotFound, "no such scene");`.
inline tl::unexpected<Error> Fail(ErrorCode code, std::string message,
                                  std::vector<FieldViolation> violations = {}) {
  return tl::unexpected<Error>(Error{code, std::move(message), std::move(violations)});
}

/// Builds an invalid-argument error for a single field.
inline tl::unexpected<Error> FailField(std::string pointer, std::string detail) {
  std::string message = pointer + ": " + detail;
  return Fail(ErrorCode::kInvalidArgument, std::move(message),
              {FieldViolation{std::move(pointer), std::move(detail)}});
}

}  // namespace dismantle
