#include "db/codec.h"

#include <charconv>

namespace dismantle::db {
namespace {

constexpr size_t kMaxTokenChars = 512;
constexpr char kHexDigits[] = "0123456789abcdef";

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

void PutLittleEndian(std::string& out, uint64_t value, int bytes) {
  for (int i = 0; i < bytes; ++i)
    out.push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

uint64_t GetLittleEndian(std::string_view in, size_t at, int bytes) {
  uint64_t value = 0;
  for (int i = 0; i < bytes; ++i) {
    value |= uint64_t{static_cast<unsigned char>(in[at + i])} << (8 * i);
  }
  return value;
}

tl::unexpected<Error> BadToken() {
  return Fail(ErrorCode::kInvalidArgument, "page_token is malformed or from another listing");
}

}  // namespace

std::string EncodeGraphNodes(const std::vector<GraphNode>& nodes) {
  std::string out;
  out.reserve(nodes.size() * kGraphNodeBytes);
  for (const GraphNode& node : nodes) {
    PutLittleEndian(out, node.mask, 8);
    out.push_back(static_cast<char>(node.decided_by));
  }
  return out;
}

Result<std::vector<GraphNode>> DecodeGraphNodes(std::string_view bytes) {
  if (bytes.size() % kGraphNodeBytes != 0) {
    return Fail(ErrorCode::kInternal,
                "corrupt graph: node blob of " + std::to_string(bytes.size()) + " bytes");
  }
  std::vector<GraphNode> nodes(bytes.size() / kGraphNodeBytes);
  for (size_t i = 0; i < nodes.size(); ++i) {
    const size_t at = i * kGraphNodeBytes;
    const auto decision = static_cast<unsigned char>(bytes[at + 8]);
    if (decision > static_cast<unsigned char>(Decision::kClustersC)) {
      return Fail(ErrorCode::kInternal, "corrupt graph: node " + std::to_string(i) +
                                            " has decision byte " + std::to_string(decision));
    }
    nodes[i].mask = GetLittleEndian(bytes, at, 8);
    nodes[i].decided_by = static_cast<Decision>(decision);
  }
  return nodes;
}

std::string EncodeOrder(const std::vector<int>& order) {
  std::string out;
  out.reserve(order.size() * 4);
  for (int body : order)
    PutLittleEndian(out, static_cast<uint32_t>(body), 4);
  return out;
}

Result<std::vector<int>> DecodeOrder(std::string_view bytes) {
  if (bytes.size() % 4 != 0) {
    return Fail(ErrorCode::kInternal,
                "corrupt demonstration: order of " + std::to_string(bytes.size()) + " bytes");
  }
  std::vector<int> order(bytes.size() / 4);
  for (size_t i = 0; i < order.size(); ++i) {
    order[i] = static_cast<int>(static_cast<uint32_t>(GetLittleEndian(bytes, i * 4, 4)));
  }
  return order;
}

std::string EncodePageToken(char listing, const PageKey& key) {
  // Hex of "<listing>.<created_at_ms>.<id>": opaque to clients, trivial to validate.
  const std::string plain =
      std::string(1, listing) + "." + std::to_string(key.created_at_ms) + "." + key.id;
  std::string out;
  out.reserve(plain.size() * 2);
  for (unsigned char c : plain) {
    out.push_back(kHexDigits[c >> 4]);
    out.push_back(kHexDigits[c & 0xf]);
  }
  return out;
}

Result<PageKey> DecodePageToken(char listing, std::string_view token) {
  if (token.empty() || token.size() > kMaxTokenChars || token.size() % 2 != 0) return BadToken();
  std::string plain;
  plain.reserve(token.size() / 2);
  for (size_t i = 0; i < token.size(); i += 2) {
    const int hi = HexValue(token[i]);
    const int lo = HexValue(token[i + 1]);
    if (hi < 0 || lo < 0) return BadToken();
    plain.push_back(static_cast<char>(hi * 16 + lo));
  }
  if (plain.size() < 5 || plain[0] != listing || plain[1] != '.') return BadToken();
  const size_t dot = plain.find('.', 2);
  if (dot == std::string::npos || dot == 2 || dot + 1 >= plain.size()) return BadToken();
  PageKey key;
  const char* first = plain.data() + 2;
  const char* last = plain.data() + dot;
  const auto [end, ec] = std::from_chars(first, last, key.created_at_ms);
  if (ec != std::errc() || end != last || key.created_at_ms < 0) return BadToken();
  key.id = plain.substr(dot + 1);
  for (char c : key.id) {
    if (static_cast<unsigned char>(c) < 0x21 || static_cast<unsigned char>(c) > 0x7e) {
      return BadToken();
    }
  }
  return key;
}

int EncodeVerdict(Verdict verdict) {
  switch (verdict) {
    case Verdict::kStable: return 0;
    case Verdict::kUnstable: return 1;
    case Verdict::kUndecided: return 2;
  }
  return 2;
}

Result<Verdict> DecodeVerdict(int64_t stored) {
  switch (stored) {
    case 0: return Verdict::kStable;
    case 1: return Verdict::kUnstable;
    case 2: return Verdict::kUndecided;
    default: return Fail(ErrorCode::kInternal, "unknown stored verdict " + std::to_string(stored));
  }
}

}  // namespace dismantle::db
