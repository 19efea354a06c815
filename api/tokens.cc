#include "api/tokens.h"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/rand.h>
#include <sys/stat.h>

namespace dismantle::api {

namespace {

bool IsHex64(const std::string& s) {
  if (s.size() != 64) return false;
  for (char c : s) {
    if (!std::isxdigit(static_cast<unsigned char>(c)) ||
        std::isupper(static_cast<unsigned char>(c)))
      return false;
  }
  return true;
}

bool ValidName(const std::string& name) {
  if (name.empty() || name.size() > 64) return false;
  for (char c : name) {
    const auto u = static_cast<unsigned char>(c);
    if (!(std::isalnum(u) || c == '-' || c == '_' || c == '.' || c == '@')) return false;
  }
  return true;
}

}  // namespace

const char* TokenScopeName(TokenScope scope) {
  return scope == TokenScope::kWrite ? "write" : "read";
}

Result<TokenSet> TokenSet::Parse(const std::string& text) {
  TokenSet set;
  std::set<std::string> names;
  std::istringstream lines(text);
  std::string line;
  for (int number = 1; std::getline(lines, line); ++number) {
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream fields(line);
    std::string hash, scope, name, extra;
    fields >> hash >> scope >> name >> extra;
    const std::string where = "token file line " + std::to_string(number);
    if (hash.rfind("sha256:", 0) != 0 || !IsHex64(hash.substr(7))) {
      return Fail(ErrorCode::kInvalidArgument,
                  where + ": the first field must be sha256:<64 lower-case hex digits>");
    }
    if (scope != "read" && scope != "write") {
      return Fail(ErrorCode::kInvalidArgument, where + ": the scope must be read or write");
    }
    if (!ValidName(name) || !extra.empty()) {
      return Fail(ErrorCode::kInvalidArgument,
                  where + ": the third field must be a name (letters, digits, - _ . @), last");
    }
    if (!names.insert(name).second) {
      return Fail(ErrorCode::kInvalidArgument, where + ": the name " + name + " is used twice");
    }
    set.entries_.push_back(
        {hash.substr(7), scope == "write" ? TokenScope::kWrite : TokenScope::kRead, name});
  }
  return set;
}

Result<TokenSet> TokenSet::Load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (errno == ENOENT) return Fail(ErrorCode::kNotFound, "no token file " + path);
    return Fail(ErrorCode::kUnavailable,
                "cannot read the token file " + path + ": " + std::strerror(errno));
  }
  std::ostringstream text;
  text << in.rdbuf();
  auto set = Parse(text.str());
  if (!set) {
    return Fail(ErrorCode::kInvalidArgument, path + ": " + set.error().message);
  }
  return set;
}

std::optional<TokenEntry> TokenSet::Find(const std::string& token) const {
  const std::string hash = HashToken(token);
  std::optional<TokenEntry> found;
  // Every entry is compared, each in constant time: the time says nothing of which matched.
  for (const TokenEntry& e : entries_) {
    if (CRYPTO_memcmp(e.hash_hex.data(), hash.data(), hash.size()) == 0) found = e;
  }
  return found;
}

std::string NewToken() {
  std::array<unsigned char, 32> bytes{};
  if (RAND_bytes(bytes.data(), static_cast<int>(bytes.size())) != 1) {
    // OpenSSL's generator cannot fail once seeded from the kernel; refuse to make a weak token.
    std::abort();
  }
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
  std::string out = "dsm_";
  uint32_t acc = 0;
  int bits = 0;
  for (unsigned char b : bytes) {
    acc = (acc << 8) | b;
    bits += 8;
    while (bits >= 6) {
      bits -= 6;
      out += kAlphabet[(acc >> bits) & 63];
    }
  }
  if (bits > 0) out += kAlphabet[(acc << (6 - bits)) & 63];
  return out;
}

std::string HashToken(const std::string& token) {
  std::array<unsigned char, EVP_MAX_MD_SIZE> digest{};
  unsigned int size = 0;
  EVP_Digest(token.data(), token.size(), digest.data(), &size, EVP_sha256(), nullptr);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < size; ++i) {
    out += kHex[digest[i] >> 4];
    out += kHex[digest[i] & 15];
  }
  return out;
}

std::string TokenLine(const std::string& token, TokenScope scope, const std::string& name) {
  return "sha256:" + HashToken(token) + " " + TokenScopeName(scope) + " " + name + "\n";
}

Result<std::string> AddToken(const std::string& path, TokenScope scope, const std::string& name) {
  if (!ValidName(name)) {
    return Fail(ErrorCode::kInvalidArgument,
                "a token name is 1-64 letters, digits, - _ . or @ (got \"" + name + "\")");
  }
  auto existing = TokenSet::Load(path);
  if (!existing && existing.error().code != ErrorCode::kNotFound) {
    return tl::unexpected(existing.error());
  }
  if (existing) {
    for (const TokenEntry& e : existing->entries()) {
      if (e.name == name) {
        return Fail(ErrorCode::kInvalidArgument, "the token name " + name + " is taken in " + path);
      }
    }
  }
  const int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0600);
  if (fd < 0) {
    return Fail(ErrorCode::kUnavailable, "cannot write " + path + ": " + std::strerror(errno));
  }
  const std::string token = NewToken();
  const std::string line = TokenLine(token, scope, name);
  const bool ok =
      write(fd, line.data(), line.size()) == static_cast<ssize_t>(line.size()) && fsync(fd) == 0;
  close(fd);
  if (!ok)
    return Fail(ErrorCode::kUnavailable, "cannot write " + path + ": " + std::strerror(errno));
  return token;
}

}  // namespace dismantle::api
