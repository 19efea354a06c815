#pragma once
// A layered drawing of the graph for the viewer: layer = bodies removed, order inside a layer
// by barycenter sweeps, coordinates per node. Thousands of nodes in well under a second.

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "core/graph/disassembly_graph.h"

namespace dismantle {

/// Position of one node.
struct NodePosition {
  int layer = 0;   ///< bodies removed from the root
  int order = 0;   ///< rank inside its layer
  double x = 0.0;  ///< horizontal coordinate (layer-local spacing 1, centred on 0)
  double y = 0.0;  ///< vertical coordinate (= layer)
};

/// Options of the layout.
struct LayoutOptions {
  int sweeps = 4;  ///< down-and-up barycenter passes
};

/// Lays out every node of `graph`.
std::unordered_map<uint64_t, NodePosition> LayeredLayout(const DisassemblyGraph& graph,
                                                         const LayoutOptions& options = {});

}  // namespace dismantle
