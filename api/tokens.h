#pragma once
// API tokens: random bearer tokens, kept at rest as SHA-256 hashes in a token file, each with a
// scope (read: GET requests; write: every request) and a name (who holds it; the name is what
// quotas and idempotency keys are scoped by).
//
// The file has one token a line, `sha256:<64 hex> <scope> <name>`; blank lines and lines
// starting with # are ignored. A token is "dsm_" and 43 characters of base64url (256 random
// bits from OpenSSL), shown once when it is made.

#include <optional>
#include <string>
#include <vector>

#include "core/common/error.h"

namespace dismantle::api {

enum class TokenScope { kRead, kWrite };

/// "read" or "write".
const char* TokenScopeName(TokenScope scope);

struct TokenEntry {
  std::string hash_hex;  ///< SHA-256 of the token, lower-case hex
  TokenScope scope = TokenScope::kRead;
  std::string name;
};

class TokenSet {
 public:
  /// Parses a token file's text. Errors: kInvalidArgument naming the line that is not
  /// `sha256:<hex> <scope> <name>`, or a name used twice.
  static Result<TokenSet> Parse(const std::string& text);
  /// Reads and parses `path`. Errors: kNotFound when it does not exist, kUnavailable when it
  /// cannot be read, and those of Parse.
  static Result<TokenSet> Load(const std::string& path);

  /// The entry of a presented token, if it is one of the set (compared in constant time).
  std::optional<TokenEntry> Find(const std::string& token) const;
  bool empty() const { return entries_.empty(); }
  const std::vector<TokenEntry>& entries() const { return entries_; }

 private:
  std::vector<TokenEntry> entries_;
};

/// A new random token.
std::string NewToken();
/// SHA-256 of `token` as lower-case hex.
std::string HashToken(const std::string& token);
/// The token file line of `token`.
std::string TokenLine(const std::string& token, TokenScope scope, const std::string& name);

/// Makes a token, appends its line to `path` (created with mode 0600 if missing) and returns
/// it. Errors: kInvalidArgument for a name that is empty, has spaces or is taken; kUnavailable
/// when the file cannot be written.
Result<std::string> AddToken(const std::string& path, TokenScope scope, const std::string& name);

}  // namespace dismantle::api
