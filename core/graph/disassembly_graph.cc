#include "core/graph/disassembly_graph.h"

#include <bit>
#include <cinttypes>
#include <cstdio>

namespace dismantle {

const char* DecisionName(Decision decision) {
  switch (decision) {
    case Decision::kSimulated: return "simulated";
    case Decision::kPriorA: return "A";
    case Decision::kPrecedenceB: return "B";
    case Decision::kClustersC: return "C";
  }
  return "?";
}

std::string MaskHex(uint64_t mask) {
  char buffer[24];
  std::snprintf(buffer, sizeof(buffer), "0x%" PRIx64, mask);
  return buffer;
}

size_t DisassemblyGraph::Add(uint64_t mask, Decision decided_by) {
  auto [it, inserted] = index_.emplace(mask, nodes_.size());
  if (inserted) nodes_.push_back(GraphNode{mask, decided_by});
  return it->second;
}

std::optional<GraphNode> DisassemblyGraph::Find(uint64_t mask) const {
  auto it = index_.find(mask);
  if (it == index_.end()) return std::nullopt;
  return nodes_[it->second];
}

std::vector<uint64_t> DisassemblyGraph::Children(uint64_t mask) const {
  std::vector<uint64_t> out;
  if (IsTerminal(mask)) return out;
  for (uint64_t rest = mask; rest != 0; rest &= rest - 1) {
    const uint64_t child = mask & ~(rest & (~rest + 1));
    if (Contains(child)) out.push_back(child);
  }
  return out;
}

std::vector<uint64_t> DisassemblyGraph::Parents(uint64_t mask) const {
  std::vector<uint64_t> out;
  for (uint64_t rest = root_ & ~mask; rest != 0; rest &= rest - 1) {
    const uint64_t parent = mask | (rest & (~rest + 1));
    if (Contains(parent)) out.push_back(parent);
  }
  return out;
}

int DisassemblyGraph::Level(uint64_t mask) const {
  return std::popcount(root_) - std::popcount(mask & root_);
}

}  // namespace dismantle
