#include "core/graph/graph_queries.h"

#include <algorithm>
#include <bit>
#include <set>

#include <gtest/gtest.h>

#include "tests/support/graph_fixtures.h"

namespace dismantle {
namespace {

using testing::CompleteGraph;

// A 3-box tower (body 0 at the bottom): only the top box can be removed.
DisassemblyGraph Tower() {
  DisassemblyGraph graph(0b111);
  for (uint64_t mask : {0b111, 0b011, 0b001})
    graph.Add(mask, Decision::kSimulated);
  return graph;
}

// True if `sequence` removes every body of `from` once, through graph nodes, ending at a terminal.
bool IsValidSequence(const DisassemblyGraph& graph, uint64_t from, const Sequence& sequence) {
  if (sequence.size() != static_cast<size_t>(std::popcount(from))) return false;
  uint64_t mask = from;
  for (size_t i = 0; i + 1 < sequence.size(); ++i) {
    const uint64_t bit = uint64_t{1} << sequence[i];
    if ((mask & bit) == 0) return false;
    mask &= ~bit;
    if (!graph.Contains(mask)) return false;
  }
  return mask == uint64_t{1} << sequence.back() && DisassemblyGraph::IsTerminal(mask);
}

size_t Position(const Sequence& sequence, int body) {
  return std::find(sequence.begin(), sequence.end(), body) - sequence.begin();
}

// The complete graph over 9 bodies has 9! sequences from the root, 1 from each terminal.
TEST(SequenceCounterTest, CompleteNineBodies) {
  const DisassemblyGraph graph = CompleteGraph(9);
  ASSERT_EQ(graph.size(), 511u);
  const SequenceCounter dut(graph);
  EXPECT_EQ(dut.Count(graph.root()).ToString(), "362880");
  EXPECT_EQ(dut.Count(graph.root()).ToUint64(), uint64_t{362880});
  EXPECT_EQ(dut.Count(0b000010000).ToString(), "1");
  EXPECT_EQ(dut.Count(0b000000111).ToString(), "6");
}

// A non-node counts zero, a dead end (no child, not terminal) counts zero, a tower counts one.
TEST(SequenceCounterTest, NonNodesDeadEndsAndTower) {
  const DisassemblyGraph tower = Tower();
  const SequenceCounter dut(tower);
  EXPECT_EQ(dut.Count(0b111).ToString(), "1");
  EXPECT_TRUE(dut.Count(0b110).IsZero());
  EXPECT_TRUE(dut.Count(0).IsZero());

  DisassemblyGraph stuck(0b11);
  stuck.Add(0b11, Decision::kSimulated);
  const SequenceCounter stuck_counter(stuck);
  EXPECT_TRUE(stuck_counter.Count(0b11).IsZero());
}

// The tower has exactly one sequence: top, middle, bottom.
TEST(SequencesPageTest, TowerHasOneSequence) {
  const DisassemblyGraph graph = Tower();
  const SequenceCounter counter(graph);
  auto dut = SequencesPage(counter, graph, 0b111, BigUint(), 10);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  ASSERT_EQ(dut->size(), 1u);
  EXPECT_EQ((*dut)[0], (Sequence{2, 1, 0}));
}

// Pages over several offsets concatenate to the full list: distinct, valid, in rank order.
TEST(SequencesPageTest, PagesConcatenateToFullList) {
  const DisassemblyGraph graph = CompleteGraph(5);
  const SequenceCounter counter(graph);
  auto full = SequencesPage(counter, graph, graph.root(), BigUint(), 1000);
  ASSERT_TRUE(full.has_value());
  ASSERT_EQ(full->size(), 120u);
  // On the complete graph, "children by ascending removed body" is lexicographic order.
  EXPECT_TRUE(std::is_sorted(full->begin(), full->end()));
  EXPECT_EQ(full->front(), (Sequence{0, 1, 2, 3, 4}));
  EXPECT_EQ(full->back(), (Sequence{4, 3, 2, 1, 0}));

  std::vector<Sequence> joined;
  for (uint64_t offset = 0; offset < 130; offset += 7) {
    auto dut = SequencesPage(counter, graph, graph.root(), BigUint(offset), 7);
    ASSERT_TRUE(dut.has_value());
    EXPECT_EQ(dut->size(), offset + 7 <= 120 ? 7u : (offset < 120 ? 120 - offset : 0u));
    joined.insert(joined.end(), dut->begin(), dut->end());
  }
  EXPECT_EQ(joined, *full);
  EXPECT_EQ(std::set<Sequence>(joined.begin(), joined.end()).size(), 120u);
  for (const Sequence& sequence : joined) {
    EXPECT_TRUE(IsValidSequence(graph, graph.root(), sequence));
  }
}

// Paging works on a sparse graph too: every sequence is a real path.
TEST(SequencesPageTest, SparseGraphSequencesAreValid) {
  // 4 bodies; every subset stable except those holding body 3 without body 0 (3 rests on 0).
  DisassemblyGraph graph(0b1111);
  for (uint64_t mask = 0b1111; mask != 0; --mask) {
    if ((mask & 0b1000) != 0 && (mask & 0b0001) == 0) continue;
    graph.Add(mask, Decision::kSimulated);
  }
  const SequenceCounter counter(graph);
  const uint64_t total = *counter.Count(0b1111).ToUint64();
  EXPECT_EQ(total, 12u);  // 4!/2: body 3 before body 0
  auto dut = SequencesPage(counter, graph, 0b1111, BigUint(), 100);
  ASSERT_TRUE(dut.has_value());
  ASSERT_EQ(dut->size(), total);
  EXPECT_EQ(std::set<Sequence>(dut->begin(), dut->end()).size(), total);
  for (const Sequence& sequence : *dut) {
    EXPECT_TRUE(IsValidSequence(graph, 0b1111, sequence));
    EXPECT_LT(Position(sequence, 3), Position(sequence, 0));
  }
}

// Sequences from an inner node list only that node's bodies.
TEST(SequencesPageTest, FromInnerNode) {
  const DisassemblyGraph graph = CompleteGraph(4);
  const SequenceCounter counter(graph);
  auto dut = SequencesPage(counter, graph, 0b1011, BigUint(), 100);
  ASSERT_TRUE(dut.has_value());
  ASSERT_EQ(dut->size(), 6u);
  EXPECT_EQ(dut->front(), (Sequence{0, 1, 3}));
  for (const Sequence& sequence : *dut)
    EXPECT_TRUE(IsValidSequence(graph, 0b1011, sequence));
  auto terminal = SequencesPage(counter, graph, 0b0100, BigUint(), 100);
  ASSERT_TRUE(terminal.has_value());
  EXPECT_EQ(*terminal, (std::vector<Sequence>{{2}}));
}

// An offset at or beyond the end gives an empty page; a non-node is not found.
TEST(SequencesPageTest, OffsetBeyondEndAndNonNode) {
  const DisassemblyGraph graph = CompleteGraph(4);
  const SequenceCounter counter(graph);
  for (const BigUint& offset : {BigUint(24), BigUint(25), BigUint(~uint64_t{0}) + BigUint(5)}) {
    auto dut = SequencesPage(counter, graph, graph.root(), offset, 10);
    ASSERT_TRUE(dut.has_value());
    EXPECT_TRUE(dut->empty());
  }
  auto last = SequencesPage(counter, graph, graph.root(), BigUint(23), 10);
  ASSERT_TRUE(last.has_value());
  EXPECT_EQ(*last, (std::vector<Sequence>{{3, 2, 1, 0}}));
  auto missing = SequencesPage(counter, graph, 0b10000, BigUint(), 10);
  ASSERT_FALSE(missing.has_value());
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
}

// The 21-body complete graph (2^21 - 1 nodes) and its counter, built once for the suite.
class TwentyOneBodiesTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    graph_ = new DisassemblyGraph(CompleteGraph(21));
    counter_ = new SequenceCounter(*graph_);
  }
  static void TearDownTestSuite() {
    delete counter_;
    delete graph_;
    counter_ = nullptr;
    graph_ = nullptr;
  }
  static DisassemblyGraph* graph_;
  static SequenceCounter* counter_;
};
DisassemblyGraph* TwentyOneBodiesTest::graph_ = nullptr;
SequenceCounter* TwentyOneBodiesTest::counter_ = nullptr;

// 21 bodies give 21! sequences, past 2^64, counted exactly and without deep recursion.
TEST_F(TwentyOneBodiesTest, CountPastSixtyFourBits) {
  const SequenceCounter& dut = *counter_;
  EXPECT_EQ(dut.Count(graph_->root()).ToString(), "51090942171709440000");
  EXPECT_FALSE(dut.Count(graph_->root()).ToUint64().has_value());
  EXPECT_EQ(dut.Count(graph_->root() >> 1).ToString(), "2432902008176640000");  // 20!
}

// Ranks past 2^64 unrank to valid sequences; the last rank is the reverse order.
TEST_F(TwentyOneBodiesTest, PageRanksPastSixtyFourBits) {
  const BigUint total = counter_->Count(graph_->root());
  auto dut = SequencesPage(*counter_, *graph_, graph_->root(), total - BigUint(2), 5);
  ASSERT_TRUE(dut.has_value());
  ASSERT_EQ(dut->size(), 2u);
  Sequence last(21);
  for (int i = 0; i < 21; ++i)
    last[i] = 20 - i;
  EXPECT_EQ((*dut)[1], last);
  EXPECT_TRUE(IsValidSequence(*graph_, graph_->root(), (*dut)[0]));
}

// In the tower the bottom box needs the two above it gone; the top one is free at once.
TEST(FewestRemovalsToFreeTest, Tower) {
  const DisassemblyGraph graph = Tower();
  auto bottom = FewestRemovalsToFree(graph, 0);
  ASSERT_TRUE(bottom.has_value()) << bottom.error().ToString();
  EXPECT_EQ(*bottom, (Sequence{2, 1}));
  auto middle = FewestRemovalsToFree(graph, 1);
  ASSERT_TRUE(middle.has_value());
  EXPECT_EQ(*middle, (Sequence{2}));
  auto top = FewestRemovalsToFree(graph, 2);
  ASSERT_TRUE(top.has_value());
  EXPECT_TRUE(top->empty());
}

// Breadth-first search picks the shorter of two ways to free a body.
TEST(FewestRemovalsToFreeTest, PrefersFewestRemovals) {
  // Removing 2 then 1 leaves body 0 alone; removing only 1 lets 0 go from {0, 2}.
  DisassemblyGraph dut(0b111);
  for (uint64_t mask : {0b111, 0b011, 0b001, 0b101, 0b100})
    dut.Add(mask, Decision::kSimulated);
  auto removed = FewestRemovalsToFree(dut, 0);
  ASSERT_TRUE(removed.has_value());
  EXPECT_EQ(*removed, (Sequence{1}));
}

// Bodies outside the root are invalid; a body that can never be freed is not found.
TEST(FewestRemovalsToFreeTest, Errors) {
  const DisassemblyGraph tower = Tower();
  for (int bad : {-1, 3, 64}) {
    auto dut = FewestRemovalsToFree(tower, bad);
    ASSERT_FALSE(dut.has_value());
    EXPECT_EQ(dut.error().code, ErrorCode::kInvalidArgument);
  }
  DisassemblyGraph stuck(0b11);
  stuck.Add(0b11, Decision::kSimulated);
  auto dut = FewestRemovalsToFree(stuck, 0);
  ASSERT_FALSE(dut.has_value());
  EXPECT_EQ(dut.error().code, ErrorCode::kNotFound);
  auto no_root = FewestRemovalsToFree(DisassemblyGraph(0b11), 0);
  ASSERT_FALSE(no_root.has_value());
  EXPECT_EQ(no_root.error().code, ErrorCode::kNotFound);
}

// A constraint orders two bodies; the sequence stays a full valid sequence.
TEST(ConstrainedSequenceTest, OrdersBodies) {
  const DisassemblyGraph graph = CompleteGraph(3);
  auto dut = ConstrainedSequence(graph, graph.root(), {{0, 1}});
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  EXPECT_TRUE(IsValidSequence(graph, graph.root(), *dut));
  EXPECT_LT(Position(*dut, 0), Position(*dut, 1));

  auto reversed = ConstrainedSequence(graph, graph.root(), {{2, 0}, {1, 0}, {2, 1}});
  ASSERT_TRUE(reversed.has_value());
  EXPECT_EQ(*reversed, (Sequence{2, 1, 0}));
}

// The terminal body counts as removed last, so a constraint can put it there.
TEST(ConstrainedSequenceTest, TerminalBodyIsLast) {
  const DisassemblyGraph graph = CompleteGraph(2);
  auto dut = ConstrainedSequence(graph, graph.root(), {{1, 0}});
  ASSERT_TRUE(dut.has_value());
  EXPECT_EQ(*dut, (Sequence{1, 0}));
}

// Constraints combine with the graph's own precedence into the one possible order.
TEST(ConstrainedSequenceTest, CombinesWithGraphPrecedence) {
  // 4 bodies, body 3 rests on body 0: 3 must go before 0. Ask 0 before 2 and 2 before 1.
  DisassemblyGraph graph(0b1111);
  for (uint64_t mask = 0b1111; mask != 0; --mask) {
    if ((mask & 0b1000) != 0 && (mask & 0b0001) == 0) continue;
    graph.Add(mask, Decision::kSimulated);
  }
  auto dut = ConstrainedSequence(graph, 0b1111, {{0, 2}, {2, 1}});
  ASSERT_TRUE(dut.has_value());
  EXPECT_EQ(*dut, (Sequence{3, 0, 2, 1}));
}

// The search backs out of a node with no way down and finds the sequence that exists.
TEST(ConstrainedSequenceTest, BacktracksFromDeadEnd) {
  // Removing body 0 first reaches {1, 2}, which has no stable child.
  DisassemblyGraph graph(0b111);
  for (uint64_t mask : {0b111, 0b110, 0b011, 0b001})
    graph.Add(mask, Decision::kSimulated);
  auto dut = ConstrainedSequence(graph, 0b111, {{2, 0}});
  ASSERT_TRUE(dut.has_value());
  EXPECT_EQ(*dut, (Sequence{2, 1, 0}));
}

// Contradictory constraints, or ones the graph cannot meet, give kNotFound.
TEST(ConstrainedSequenceTest, Unsatisfiable) {
  const DisassemblyGraph graph = CompleteGraph(3);
  auto dut = ConstrainedSequence(graph, graph.root(), {{0, 1}, {1, 0}});
  ASSERT_FALSE(dut.has_value());
  EXPECT_EQ(dut.error().code, ErrorCode::kNotFound);
  auto cycle = ConstrainedSequence(graph, graph.root(), {{0, 1}, {1, 2}, {2, 0}});
  ASSERT_FALSE(cycle.has_value());
  EXPECT_EQ(cycle.error().code, ErrorCode::kNotFound);
  auto tower = ConstrainedSequence(Tower(), 0b111, {{0, 2}});
  ASSERT_FALSE(tower.has_value());
  EXPECT_EQ(tower.error().code, ErrorCode::kNotFound);
}

// Pairs naming a body outside `from` are ignored; malformed pairs are invalid arguments.
TEST(ConstrainedSequenceTest, OutsideBodiesAndMalformedPairs) {
  const DisassemblyGraph graph = CompleteGraph(4);
  auto dut = ConstrainedSequence(graph, 0b0011, {{3, 0}, {1, 2}, {1, 0}});
  ASSERT_TRUE(dut.has_value());
  EXPECT_EQ(*dut, (Sequence{1, 0}));
  for (const auto& bad : {std::pair{1, 1}, std::pair{0, 64}, std::pair{-1, 0}}) {
    auto error = ConstrainedSequence(graph, graph.root(), {bad});
    ASSERT_FALSE(error.has_value());
    EXPECT_EQ(error.error().code, ErrorCode::kInvalidArgument);
  }
  auto missing = ConstrainedSequence(graph, 0b10000, {});
  ASSERT_FALSE(missing.has_value());
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
}

// A path between two nodes removes one body per step, through nodes only.
TEST(PathBetweenTest, ChainOfNodes) {
  const DisassemblyGraph graph = CompleteGraph(4);
  auto dut = PathBetween(graph, 0b1111, 0b0100);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  ASSERT_EQ(dut->size(), 4u);
  EXPECT_EQ(dut->front(), 0b1111u);
  EXPECT_EQ(dut->back(), 0b0100u);
  for (size_t i = 0; i + 1 < dut->size(); ++i) {
    EXPECT_TRUE(graph.Contains((*dut)[i]));
    const uint64_t removed = (*dut)[i] & ~(*dut)[i + 1];
    EXPECT_EQ(std::popcount(removed), 1);
    EXPECT_EQ((*dut)[i + 1] | removed, (*dut)[i]);
  }
  auto same = PathBetween(graph, 0b0110, 0b0110);
  ASSERT_TRUE(same.has_value());
  EXPECT_EQ(*same, (std::vector<uint64_t>{0b0110}));

  auto tower = PathBetween(Tower(), 0b111, 0b001);
  ASSERT_TRUE(tower.has_value());
  EXPECT_EQ(*tower, (std::vector<uint64_t>{0b111, 0b011, 0b001}));
}

// The search backs out of a branch that never reaches the target.
TEST(PathBetweenTest, BacktracksFromDeadBranch) {
  // From 1111 to 0001 the first branch tried (remove body 1, to 1101) has no way down.
  DisassemblyGraph dut(0b1111);
  for (uint64_t mask : {0b1111, 0b1101, 0b1011, 0b0011, 0b0001})
    dut.Add(mask, Decision::kSimulated);
  auto path = PathBetween(dut, 0b1111, 0b0001);
  ASSERT_TRUE(path.has_value());
  EXPECT_EQ(*path, (std::vector<uint64_t>{0b1111, 0b1011, 0b0011, 0b0001}));
}

// Non-nodes, non-subsets and unreachable targets are not found.
TEST(PathBetweenTest, Errors) {
  const DisassemblyGraph tower = Tower();
  for (auto [from, to] :
       {std::pair<uint64_t, uint64_t>{0b111, 0b010}, {0b011, 0b111}, {0b110, 0b001}}) {
    auto dut = PathBetween(tower, from, to);
    ASSERT_FALSE(dut.has_value());
    EXPECT_EQ(dut.error().code, ErrorCode::kNotFound);
  }
  DisassemblyGraph split(0b111);
  for (uint64_t mask : {0b111, 0b011, 0b001, 0b100})
    split.Add(mask, Decision::kSimulated);
  auto dut = PathBetween(split, 0b111, 0b100);
  ASSERT_FALSE(dut.has_value());
  EXPECT_EQ(dut.error().code, ErrorCode::kNotFound);
}

}  // namespace
}  // namespace dismantle
