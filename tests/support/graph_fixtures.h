#pragma once
// Hand-built disassembly graphs for the graph tests.

#include <cstdint>

#include "core/graph/disassembly_graph.h"

namespace dismantle::testing {

/// Every non-empty subset of n isolated bodies is stable: 2^n - 1 nodes, n! sequences.
inline DisassemblyGraph CompleteGraph(int n) {
  const uint64_t root = (uint64_t{1} << n) - 1;
  DisassemblyGraph graph(root);
  for (uint64_t mask = root; mask != 0; --mask)
    graph.Add(mask, Decision::kSimulated);
  return graph;
}

}  // namespace dismantle::testing
