#pragma once
// The disassembly graph of Algorithm 1: stable configurations (64-bit body masks) reachable from
// the root by removing one body at a time. An arc X_i -> X_j exists exactly when both are nodes
// and X_j = X_i minus one body (every stable node is expanded, so no arc is missing).

#include <cstdint>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

namespace dismantle {

/// How a configuration's stability was decided.
enum class Decision : uint8_t {
  kSimulated,    ///< a stability check ran to the end and found it stable
  kPriorA,       ///< optimization A: a demonstration prefix
  kPrecedenceB,  ///< optimization B: the precedence rule
  kClustersC,    ///< optimization C: every cluster known stable, merged without simulation
};

/// Returns "simulated", "A", "B" or "C".
const char* DecisionName(Decision decision);

/// A mask as the API writes it: lower-case hexadecimal with "0x" ("0x1f").
std::string MaskHex(uint64_t mask);

/// One node: a stable configuration.
struct GraphNode {
  uint64_t mask = 0;
  Decision decided_by = Decision::kSimulated;
};

/// The graph. Nodes are added by the builder; queries and the layout read it.
class DisassemblyGraph {
 public:
  DisassemblyGraph() = default;
  /// An empty graph over the root configuration `root` (all movable bodies).
  explicit DisassemblyGraph(uint64_t root) : root_(root) {}

  /// The root configuration (it is a node only if it was found stable).
  uint64_t root() const { return root_; }
  /// Nodes in insertion order (the builder inserts level by level).
  const std::vector<GraphNode>& nodes() const { return nodes_; }
  size_t size() const { return nodes_.size(); }

  /// Adds a node (no-op if present). Returns its index.
  size_t Add(uint64_t mask, Decision decided_by);
  /// True if `mask` is a node.
  bool Contains(uint64_t mask) const { return index_.count(mask) != 0; }
  /// The node of `mask`, if any.
  std::optional<GraphNode> Find(uint64_t mask) const;

  /// Nodes reached by removing one body from `mask` (ascending by removed body index).
  std::vector<uint64_t> Children(uint64_t mask) const;
  /// Nodes from which removing one body gives `mask` (ascending by added body index).
  std::vector<uint64_t> Parents(uint64_t mask) const;
  /// Bodies removed from the root to reach `mask`.
  int Level(uint64_t mask) const;
  /// Terminal nodes hold a single body.
  static bool IsTerminal(uint64_t mask) { return mask != 0 && (mask & (mask - 1)) == 0; }

 private:
  uint64_t root_ = 0;
  std::vector<GraphNode> nodes_;
  std::unordered_map<uint64_t, size_t> index_;
};

}  // namespace dismantle
