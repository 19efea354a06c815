#pragma once
// Queries on a disassembly graph: counting and paging sequences, selective disassembly,
// constrained sequences, paths between nodes. Pure functions of the graph; no I/O.
//
// A destructive disassembly sequence from node X is the order in which the bodies of X are
// removed along a path to a terminal node, the terminal's single body last (so it lists every
// body of X exactly once).

#include <cstdint>
#include <optional>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "core/common/error.h"
#include "core/graph/disassembly_graph.h"

namespace dismantle {

/// An unsigned integer of any size (sequence counts pass 2^64 from 21 bodies).
class BigUint {
 public:
  BigUint() = default;
  explicit BigUint(uint64_t value);
  /// Parses a decimal string (digits only, leading zeros allowed, at most 1000 digits).
  /// Errors: kInvalidArgument if it is not one.
  static Result<BigUint> FromString(const std::string& decimal);
  BigUint& operator+=(const BigUint& other);
  friend BigUint operator+(BigUint a, const BigUint& b) { return a += b; }
  friend bool operator==(const BigUint& a, const BigUint& b) { return a.limbs_ == b.limbs_; }
  friend bool operator<(const BigUint& a, const BigUint& b);
  /// a - b for a >= b.
  friend BigUint operator-(const BigUint& a, const BigUint& b);
  bool IsZero() const { return limbs_.empty(); }
  /// The value if it fits 64 bits.
  std::optional<uint64_t> ToUint64() const;
  /// Decimal representation ("0" for zero).
  std::string ToString() const;

 private:
  std::vector<uint32_t> limbs_;  // little-endian base 2^32, no trailing zeros
};

/// Number of sequences from every node, memoised; built once per graph.
class SequenceCounter {
 public:
  explicit SequenceCounter(const DisassemblyGraph& graph);
  /// Sequences from `mask` (zero if it is not a node, one if it is terminal).
  const BigUint& Count(uint64_t mask) const;

 private:
  const DisassemblyGraph& graph_;
  std::unordered_map<uint64_t, BigUint> counts_;
  BigUint zero_;
};

/// A removal order: body indices, first removed first.
using Sequence = std::vector<int>;

/// Sequences from `from` with ranks [offset, offset + count) in a fixed order (children by
/// ascending removed body), computed by unranking: no state between pages. The page is clipped
/// at the total; an offset at or past it gives an empty page. `counter` must be built from
/// `graph`. Errors: kNotFound if `from` is not a node.
Result<std::vector<Sequence>> SequencesPage(const SequenceCounter& counter,
                                            const DisassemblyGraph& graph, uint64_t from,
                                            const BigUint& offset, size_t count);

/// The fewest removals from the root after which `target` (a body index) can be removed
/// through a stable configuration, or is alone. Returns the bodies to remove first, in order.
/// Errors: kInvalidArgument if `target` is not a body of the root; kNotFound when the root is
/// not a node or no path frees it.
Result<Sequence> FewestRemovalsToFree(const DisassemblyGraph& graph, int target);

/// A sequence from `from` that removes a before b for every (a, b) in `before`; the terminal's
/// body counts as removed last. Pairs naming a body outside `from` are ignored (they say nothing
/// about the removals from `from` on). Errors: kInvalidArgument for an index outside 0..63 or a
/// pair (a, a); kNotFound when `from` is not a node or no sequence meets the constraints.
Result<Sequence> ConstrainedSequence(const DisassemblyGraph& graph, uint64_t from,
                                     const std::vector<std::pair<int, int>>& before);

/// A path of nodes from `from` down to `to` (`to` a subset of `from`), both included.
/// Errors: kNotFound when none exists or the nodes are not in the graph.
Result<std::vector<uint64_t>> PathBetween(const DisassemblyGraph& graph, uint64_t from,
                                          uint64_t to);

}  // namespace dismantle
