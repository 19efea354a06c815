#include "core/graph/layered_layout.h"

#include <algorithm>
#include <bit>
#include <map>

#include <gtest/gtest.h>

#include "tests/support/graph_fixtures.h"

namespace dismantle {
namespace {

using testing::CompleteGraph;

uint64_t Binomial(int n, int k) {
  uint64_t out = 1;
  for (int i = 1; i <= k; ++i)
    out = out * (n - k + i) / i;
  return out;
}

// Checks layer = Level, y = layer, each layer's orders a permutation, x centred on 0.
// Returns the layer sizes.
std::vector<size_t> CheckConsistent(const DisassemblyGraph& graph,
                                    const std::unordered_map<uint64_t, NodePosition>& positions) {
  EXPECT_EQ(positions.size(), graph.size());
  std::map<int, std::vector<int>> orders;
  for (const GraphNode& node : graph.nodes()) {
    auto it = positions.find(node.mask);
    if (it == positions.end()) {
      ADD_FAILURE() << "no position for " << node.mask;
      continue;
    }
    EXPECT_EQ(it->second.layer, graph.Level(node.mask));
    EXPECT_EQ(it->second.y, static_cast<double>(it->second.layer));
    orders[it->second.layer].push_back(it->second.order);
  }
  std::vector<size_t> sizes;
  for (auto& [layer, list] : orders) {
    EXPECT_EQ(layer, static_cast<int>(sizes.size()));
    std::sort(list.begin(), list.end());
    for (size_t i = 0; i < list.size(); ++i) {
      if (list[i] != static_cast<int>(i)) {
        ADD_FAILURE() << "layer " << layer << " orders are not a permutation";
        break;
      }
    }
    sizes.push_back(list.size());
  }
  for (const auto& [mask, position] : positions) {
    (void)mask;
    const double half = (static_cast<double>(sizes[position.layer]) - 1.0) / 2.0;
    EXPECT_DOUBLE_EQ(position.x, position.order - half);
  }
  return sizes;
}

// The 9-body complete graph has layers 0..8 of sizes C(9, k), each ordered by a permutation.
TEST(LayeredLayoutTest, CompleteNineBodies) {
  const DisassemblyGraph graph = CompleteGraph(9);
  const auto dut = LayeredLayout(graph);
  const std::vector<size_t> sizes = CheckConsistent(graph, dut);
  ASSERT_EQ(sizes.size(), 9u);
  for (int k = 0; k < 9; ++k)
    EXPECT_EQ(sizes[k], Binomial(9, k)) << "layer " << k;
  EXPECT_EQ(dut.at(graph.root()).x, 0.0);
}

// A tower is a vertical line of single-node layers.
TEST(LayeredLayoutTest, TowerIsAVerticalLine) {
  DisassemblyGraph graph(0b111);
  for (uint64_t mask : {0b111, 0b011, 0b001})
    graph.Add(mask, Decision::kSimulated);
  const auto dut = LayeredLayout(graph);
  ASSERT_EQ(dut.size(), 3u);
  EXPECT_EQ(dut.at(0b001).layer, 2);
  EXPECT_EQ(dut.at(0b001).y, 2.0);
  for (const auto& [mask, position] : dut) {
    EXPECT_EQ(position.order, 0) << mask;
    EXPECT_EQ(position.x, 0.0) << mask;
  }
}

// Without sweeps a layer is ordered by mask; one sweep uncrosses two crossed arcs.
TEST(LayeredLayoutTest, SweepsUncrossArcs) {
  // Layer 1: 1011 then 1101 by mask; their only children 1010 and 0101 sit crossed.
  DisassemblyGraph graph(0b1111);
  for (uint64_t mask : {0b1111, 0b1011, 0b1101, 0b1010, 0b0101}) {
    graph.Add(mask, Decision::kSimulated);
  }
  const auto initial = LayeredLayout(graph, {.sweeps = 0});
  EXPECT_EQ(initial.at(0b1011).order, 0);
  EXPECT_EQ(initial.at(0b1101).order, 1);
  EXPECT_EQ(initial.at(0b0101).order, 0);
  EXPECT_EQ(initial.at(0b1010).order, 1);

  const auto dut = LayeredLayout(graph, {.sweeps = 1});
  CheckConsistent(graph, dut);
  EXPECT_EQ(dut.at(0b1011).order, 0);
  EXPECT_EQ(dut.at(0b1101).order, 1);
  EXPECT_EQ(dut.at(0b1010).order, 0);
  EXPECT_EQ(dut.at(0b0101).order, 1);
  EXPECT_EQ(dut.at(0b1010).x, -0.5);
  EXPECT_EQ(dut.at(0b0101).x, 0.5);
}

// An empty graph has an empty layout.
TEST(LayeredLayoutTest, EmptyGraph) {
  const DisassemblyGraph graph(0b11);
  EXPECT_TRUE(LayeredLayout(graph).empty());
}

// The 16-body complete graph (65535 nodes) is laid out, every position consistent.
TEST(LayeredLayoutTest, CompleteSixteenBodies) {
  const DisassemblyGraph graph = CompleteGraph(16);
  ASSERT_EQ(graph.size(), 65535u);
  const auto dut = LayeredLayout(graph);
  const std::vector<size_t> sizes = CheckConsistent(graph, dut);
  ASSERT_EQ(sizes.size(), 16u);
  for (int k = 0; k < 16; ++k)
    EXPECT_EQ(sizes[k], Binomial(16, k)) << "layer " << k;
}

}  // namespace
}  // namespace dismantle
