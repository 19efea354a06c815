#include "core/graph/graph_queries.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cstdio>
#include <cstdlib>
#include <unordered_set>

namespace dismantle {
namespace {

using Limbs = std::vector<uint32_t>;

// No count of a graph over at most 64 bodies passes 64! (90 digits); the cap keeps a hostile
// page token from costing quadratic time.
constexpr size_t kMaxDecimalDigits = 1000;
constexpr uint32_t kChunk = 1000000000;  // 10^9, the largest power of ten in a limb
constexpr int kChunkDigits = 9;

void Trim(Limbs& limbs) {
  while (!limbs.empty() && limbs.back() == 0)
    limbs.pop_back();
}

// limbs = limbs * factor + addend.
void MultiplyAdd(Limbs& limbs, uint32_t factor, uint32_t addend) {
  uint64_t carry = addend;
  for (uint32_t& limb : limbs) {
    const uint64_t value = static_cast<uint64_t>(limb) * factor + carry;
    limb = static_cast<uint32_t>(value);
    carry = value >> 32;
  }
  if (carry != 0) limbs.push_back(static_cast<uint32_t>(carry));
}

// limbs = limbs / divisor; returns the remainder.
uint32_t DivideSmall(Limbs& limbs, uint32_t divisor) {
  uint64_t remainder = 0;
  for (size_t i = limbs.size(); i-- > 0;) {
    const uint64_t value = (remainder << 32) | limbs[i];
    limbs[i] = static_cast<uint32_t>(value / divisor);
    remainder = value % divisor;
  }
  Trim(limbs);
  return static_cast<uint32_t>(remainder);
}

int BodyIndex(uint64_t bit) {
  return std::countr_zero(bit);
}

uint64_t LowestBit(uint64_t mask) {
  return mask & (~mask + 1);
}

// The sequence of rank `rank` from `from`; the rank must be below the count of `from`.
Sequence Unrank(const SequenceCounter& counter, uint64_t from, BigUint rank) {
  Sequence sequence;
  uint64_t mask = from;
  while (!DisassemblyGraph::IsTerminal(mask)) {
    bool descended = false;
    for (uint64_t rest = mask; rest != 0; rest &= rest - 1) {
      const uint64_t bit = LowestBit(rest);
      const BigUint& below = counter.Count(mask & ~bit);
      if (below.IsZero()) continue;
      if (rank < below) {
        sequence.push_back(BodyIndex(bit));
        mask &= ~bit;
        descended = true;
        break;
      }
      rank = rank - below;
    }
    if (!descended) {
      // Only possible if the counter was built for another graph.
      std::fprintf(stderr, "SequencesPage: counter does not match the graph at %s\n",
                   MaskHex(mask).c_str());
      std::abort();
    }
  }
  sequence.push_back(BodyIndex(mask));
  return sequence;
}

// Depth-first search for a sequence obeying precedence masks; `preds[x]` holds the bodies that
// must be gone before x is removed. The depth is at most 64, so recursion is safe.
class ConstrainedSearch {
 public:
  ConstrainedSearch(const DisassemblyGraph& graph, const std::array<uint64_t, 64>& preds)
      : graph_(graph), preds_(preds) {}

  bool Search(uint64_t mask) {
    if (DisassemblyGraph::IsTerminal(mask)) {
      // Every other body of `from` is gone, so the last body's predecessors are satisfied.
      sequence_.push_back(BodyIndex(mask));
      return true;
    }
    if (dead_.count(mask) != 0) return false;
    for (uint64_t rest = mask; rest != 0; rest &= rest - 1) {
      const uint64_t bit = LowestBit(rest);
      const int body = BodyIndex(bit);
      if ((preds_[body] & mask) != 0) continue;
      const uint64_t child = mask & ~bit;
      if (!graph_.Contains(child)) continue;
      sequence_.push_back(body);
      if (Search(child)) return true;
      sequence_.pop_back();
    }
    // Which removals are allowed depends only on the remaining bodies, so a failed node fails
    // whichever way it is reached.
    dead_.insert(mask);
    return false;
  }

  Sequence& sequence() { return sequence_; }

 private:
  const DisassemblyGraph& graph_;
  const std::array<uint64_t, 64>& preds_;
  std::unordered_set<uint64_t> dead_;
  Sequence sequence_;
};

// Depth-first search for a chain of nodes from a node down to `to`.
class PathSearch {
 public:
  PathSearch(const DisassemblyGraph& graph, uint64_t to) : graph_(graph), to_(to) {}

  bool Search(uint64_t mask) {
    path_.push_back(mask);
    if (mask == to_) return true;
    if (dead_.count(mask) == 0) {
      for (uint64_t rest = mask & ~to_; rest != 0; rest &= rest - 1) {
        const uint64_t child = mask & ~LowestBit(rest);
        if (graph_.Contains(child) && Search(child)) return true;
      }
      dead_.insert(mask);
    }
    path_.pop_back();
    return false;
  }

  std::vector<uint64_t>& path() { return path_; }

 private:
  const DisassemblyGraph& graph_;
  uint64_t to_;
  std::unordered_set<uint64_t> dead_;
  std::vector<uint64_t> path_;
};

}  // namespace

BigUint::BigUint(uint64_t value) {
  limbs_ = {static_cast<uint32_t>(value), static_cast<uint32_t>(value >> 32)};
  Trim(limbs_);
}

Result<BigUint> BigUint::FromString(const std::string& decimal) {
  if (decimal.empty()) return Fail(ErrorCode::kInvalidArgument, "empty decimal number");
  if (decimal.size() > kMaxDecimalDigits) {
    return Fail(ErrorCode::kInvalidArgument,
                "decimal number has more than " + std::to_string(kMaxDecimalDigits) + " digits");
  }
  for (char c : decimal) {
    if (c < '0' || c > '9') {
      const std::string shown = decimal.size() <= 40 ? decimal : decimal.substr(0, 40) + "...";
      return Fail(ErrorCode::kInvalidArgument, "not a decimal number: \"" + shown + "\"");
    }
  }
  BigUint out;
  // Nine digits at a time: the first chunk takes the leftover length so the rest are full.
  size_t pos = 0;
  size_t take = decimal.size() % kChunkDigits;
  if (take == 0) take = kChunkDigits;
  while (pos < decimal.size()) {
    uint32_t chunk = 0;
    uint32_t scale = 1;
    for (size_t i = 0; i < take; ++i) {
      chunk = chunk * 10 + static_cast<uint32_t>(decimal[pos + i] - '0');
      scale *= 10;
    }
    MultiplyAdd(out.limbs_, scale, chunk);
    pos += take;
    take = kChunkDigits;
  }
  Trim(out.limbs_);
  return out;
}

BigUint& BigUint::operator+=(const BigUint& other) {
  if (limbs_.size() < other.limbs_.size()) limbs_.resize(other.limbs_.size(), 0);
  uint64_t carry = 0;
  for (size_t i = 0; i < limbs_.size(); ++i) {
    const uint64_t addend = i < other.limbs_.size() ? other.limbs_[i] : 0;
    if (addend == 0 && carry == 0 && i >= other.limbs_.size()) break;
    const uint64_t sum = static_cast<uint64_t>(limbs_[i]) + addend + carry;
    limbs_[i] = static_cast<uint32_t>(sum);
    carry = sum >> 32;
  }
  if (carry != 0) limbs_.push_back(static_cast<uint32_t>(carry));
  return *this;
}

bool operator<(const BigUint& a, const BigUint& b) {
  if (a.limbs_.size() != b.limbs_.size()) return a.limbs_.size() < b.limbs_.size();
  for (size_t i = a.limbs_.size(); i-- > 0;) {
    if (a.limbs_[i] != b.limbs_[i]) return a.limbs_[i] < b.limbs_[i];
  }
  return false;
}

BigUint operator-(const BigUint& a, const BigUint& b) {
  if (a < b) {
    std::fprintf(stderr, "BigUint: %s - %s is negative\n", a.ToString().c_str(),
                 b.ToString().c_str());
    std::abort();
  }
  BigUint out = a;
  int64_t borrow = 0;
  for (size_t i = 0; i < out.limbs_.size(); ++i) {
    const int64_t subtrahend = (i < b.limbs_.size() ? b.limbs_[i] : 0) + borrow;
    if (subtrahend == 0 && i >= b.limbs_.size()) break;
    int64_t value = static_cast<int64_t>(out.limbs_[i]) - subtrahend;
    borrow = value < 0 ? 1 : 0;
    if (value < 0) value += int64_t{1} << 32;
    out.limbs_[i] = static_cast<uint32_t>(value);
  }
  Trim(out.limbs_);
  return out;
}

std::optional<uint64_t> BigUint::ToUint64() const {
  if (limbs_.size() > 2) return std::nullopt;
  uint64_t value = 0;
  for (size_t i = limbs_.size(); i-- > 0;)
    value = (value << 32) | limbs_[i];
  return value;
}

std::string BigUint::ToString() const {
  if (limbs_.empty()) return "0";
  Limbs rest = limbs_;
  std::vector<uint32_t> chunks;  // base 10^9, least significant first
  while (!rest.empty())
    chunks.push_back(DivideSmall(rest, kChunk));
  std::string out = std::to_string(chunks.back());
  char buffer[16];
  for (size_t i = chunks.size() - 1; i-- > 0;) {
    std::snprintf(buffer, sizeof(buffer), "%09u", static_cast<unsigned>(chunks[i]));
    out += buffer;
  }
  return out;
}

SequenceCounter::SequenceCounter(const DisassemblyGraph& graph) : graph_(graph) {
  // Children hold one body fewer, so processing by increasing body count finds every child's
  // count ready: no recursion, whatever the depth.
  std::array<std::vector<uint64_t>, 65> by_size;
  for (const GraphNode& node : graph_.nodes())
    by_size[std::popcount(node.mask)].push_back(node.mask);
  counts_.reserve(graph_.size());
  for (const std::vector<uint64_t>& masks : by_size) {
    for (uint64_t mask : masks) {
      BigUint count;
      if (DisassemblyGraph::IsTerminal(mask)) {
        count = BigUint(1);
      } else {
        for (uint64_t rest = mask; rest != 0; rest &= rest - 1) {
          auto it = counts_.find(mask & ~LowestBit(rest));
          if (it != counts_.end()) count += it->second;
        }
      }
      counts_.emplace(mask, std::move(count));
    }
  }
}

const BigUint& SequenceCounter::Count(uint64_t mask) const {
  auto it = counts_.find(mask);
  return it == counts_.end() ? zero_ : it->second;
}

Result<std::vector<Sequence>> SequencesPage(const SequenceCounter& counter,
                                            const DisassemblyGraph& graph, uint64_t from,
                                            const BigUint& offset, size_t count) {
  if (!graph.Contains(from)) {
    return Fail(ErrorCode::kNotFound, "configuration " + MaskHex(from) + " is not a graph node");
  }
  std::vector<Sequence> page;
  const BigUint& total = counter.Count(from);
  if (!(offset < total)) return page;
  const std::optional<uint64_t> left = (total - offset).ToUint64();
  if (left && *left < count) count = static_cast<size_t>(*left);
  page.reserve(std::min<size_t>(count, 4096));
  // Each sequence is unranked on its own, so a page needs nothing from the previous one.
  BigUint rank = offset;
  const BigUint one(1);
  for (size_t i = 0; i < count; ++i) {
    page.push_back(Unrank(counter, from, rank));
    rank += one;
  }
  return page;
}

Result<Sequence> FewestRemovalsToFree(const DisassemblyGraph& graph, int target) {
  const uint64_t root = graph.root();
  if (target < 0 || target >= 64 || (root & (uint64_t{1} << target)) == 0) {
    return Fail(ErrorCode::kInvalidArgument,
                "body " + std::to_string(target) + " is not in the root configuration");
  }
  const uint64_t target_bit = uint64_t{1} << target;
  if (!graph.Contains(root)) {
    return Fail(ErrorCode::kNotFound, "the root configuration is not a graph node");
  }
  // Breadth-first, so the first freeing node found is one with the fewest removals; `reached_from`
  // doubles as the visited set and the parent links.
  std::unordered_map<uint64_t, uint64_t> reached_from{{root, root}};
  std::vector<uint64_t> queue{root};
  for (size_t head = 0; head < queue.size(); ++head) {
    const uint64_t mask = queue[head];
    if (mask == target_bit || graph.Contains(mask & ~target_bit)) {
      Sequence removed;
      for (uint64_t at = mask; at != root;) {
        const uint64_t parent = reached_from.at(at);
        removed.push_back(BodyIndex(parent & ~at));
        at = parent;
      }
      std::reverse(removed.begin(), removed.end());
      return removed;
    }
    for (uint64_t rest = mask & ~target_bit; rest != 0; rest &= rest - 1) {
      const uint64_t child = mask & ~LowestBit(rest);
      if (graph.Contains(child) && reached_from.emplace(child, mask).second) {
        queue.push_back(child);
      }
    }
  }
  return Fail(ErrorCode::kNotFound,
              "no sequence of stable configurations frees body " + std::to_string(target));
}

Result<Sequence> ConstrainedSequence(const DisassemblyGraph& graph, uint64_t from,
                                     const std::vector<std::pair<int, int>>& before) {
  std::array<uint64_t, 64> preds{};
  for (size_t i = 0; i < before.size(); ++i) {
    const auto [a, b] = before[i];
    if (a < 0 || a >= 64 || b < 0 || b >= 64) {
      return Fail(ErrorCode::kInvalidArgument,
                  "constraint " + std::to_string(i) + " names a body index outside 0..63");
    }
    if (a == b) {
      return Fail(ErrorCode::kInvalidArgument, "constraint " + std::to_string(i) + " asks body " +
                                                   std::to_string(a) + " to precede itself");
    }
    // A pair with a body outside `from` says nothing about the removals from `from` on.
    const uint64_t a_bit = uint64_t{1} << a;
    const uint64_t b_bit = uint64_t{1} << b;
    if ((from & a_bit) != 0 && (from & b_bit) != 0) preds[b] |= a_bit;
  }
  if (!graph.Contains(from)) {
    return Fail(ErrorCode::kNotFound, "configuration " + MaskHex(from) + " is not a graph node");
  }
  ConstrainedSearch search(graph, preds);
  if (!search.Search(from)) {
    return Fail(ErrorCode::kNotFound,
                "no sequence from " + MaskHex(from) + " meets the constraints");
  }
  return std::move(search.sequence());
}

Result<std::vector<uint64_t>> PathBetween(const DisassemblyGraph& graph, uint64_t from,
                                          uint64_t to) {
  if (!graph.Contains(from) || !graph.Contains(to)) {
    return Fail(ErrorCode::kNotFound, "both ends of a path must be graph nodes");
  }
  if ((to & ~from) != 0) {
    return Fail(ErrorCode::kNotFound, MaskHex(to) + " is not a subset of " + MaskHex(from));
  }
  PathSearch search(graph, to);
  if (!search.Search(from)) {
    return Fail(ErrorCode::kNotFound, "no path from " + MaskHex(from) + " to " + MaskHex(to));
  }
  return std::move(search.path());
}

}  // namespace dismantle
