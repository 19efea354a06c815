#pragma once
// The one JSON parser of api/: nlohmann with the guards untrusted input needs. Internal to the
// api .cc files (it exposes nlohmann::json).

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "core/common/error.h"

namespace dismantle {

/// Maximum nesting of accepted JSON: dump(), copy and == of nlohmann recurse.
inline constexpr int kMaxJsonDepth = 64;

/// Escapes a JSON pointer token ("~" -> "~0", "/" -> "~1").
std::string EscapePointerToken(const std::string& token);

/// Parses `text`, rejecting nesting deeper than kMaxJsonDepth, duplicate keys, numbers that
/// overflow a double and, unless `allow_nul`, strings and keys with a NUL (\u0000: the
/// PostgreSQL store's text cannot hold one; `allow_nul` reads back what SQLite stored before).
/// Errors: kInvalidArgument whose pointer (prefixed by `prefix`) names the offending value; a
/// syntax error names the byte.
Result<nlohmann::json> ParseJson(std::string_view text, const std::string& prefix = "",
                                 bool allow_nul = false);

/// True if `error` came from ParseJson rejecting the text itself (syntax, nesting depth, a
/// number out of range) rather than a value of the document: HTTP answers those with 400.
bool IsJsonSyntaxError(const Error& error);

}  // namespace dismantle
