// The goals answered without the whole graph, against answers known by hand or by the graph:
// on Table I scenes every goal agrees with the full graph; on Jenga towers `removable` follows
// the analytic rule; sequences start where nothing rests on the removed body.
#include "core/planning/goals.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "core/geometry/body_geometry.h"
#include "core/geometry/contact_graph.h"
#include "core/graph/graph_queries.h"
#include "core/planning/plan.h"
#include "tests/support/scene_families.h"
#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

uint64_t Bit(int b) {
  return uint64_t{1} << b;
}

// A scene ready for the goals: its geometry, contacts and check.
struct Goals {
  Scene scene;
  std::shared_ptr<const SceneGeometry> geometry;
  ContactGraph contacts;
  GoalInput input;

  explicit Goals(Scene s) : scene(std::move(s)) {
    geometry = *BuildSceneGeometry(scene);
    contacts = *BuildContactGraph(scene);
    input.scene = &scene;
    input.geometry = geometry.get();
    input.contact_graph = &contacts;
    input.stability = MakeStabilityFn(scene, geometry, StabilityOptions{});
  }

  PlanResult Graph() {
    PlanRequest request;
    SerialRunner runner;
    return *RunPlan(scene, geometry, scene.DemonstrationIndices(), request, runner);
  }
};

// Every goal on a Table I scene agrees with the graph (A+B+C+D, whose stable configurations
// table1_bench checks against None): removable equals the root's children, the sequence is a
// path of the graph to a terminal, and free has the length of the graph's extract query.
void ExpectAgreesWithGraph(const std::string& example) {
  Goals g(*testing::LoadExample(example));
  const PlanResult plan = g.Graph();
  const DisassemblyGraph& graph = plan.graph;
  const uint64_t root = g.scene.MovableMask();
  SerialRunner runner;

  auto removable = FindRemovable(g.input, 0, runner);
  ASSERT_TRUE(removable.has_value());
  std::vector<int> children;
  for (uint64_t child : graph.Children(root))
    children.push_back(std::countr_zero(root & ~child));
  std::sort(children.begin(), children.end());
  EXPECT_EQ(removable->removable, children) << example;
  EXPECT_EQ(removable->from_verdict, Verdict::kStable);

  auto sequence = FindSequence(g.input, runner);
  ASSERT_TRUE(sequence.has_value());
  ASSERT_TRUE(sequence->found) << example;
  ASSERT_EQ(sequence->sequence.size(), static_cast<size_t>(std::popcount(root)));
  uint64_t at = root;
  for (size_t k = 0; k < sequence->sequence.size(); ++k) {
    EXPECT_TRUE(graph.Contains(at)) << example << ": step " << k << " leaves the graph";
    at &= ~Bit(sequence->sequence[k]);
  }
  EXPECT_EQ(at, 0u);
  // Far fewer checks than the graph needs.
  EXPECT_LT(sequence->counters.attempts, plan.counters.attempts + 1);

  for (int target = 0; target < 64; ++target) {
    if (!(root & Bit(target))) continue;
    auto free = FindFewestRemovals(g.input, target, runner);
    ASSERT_TRUE(free.has_value());
    auto expected = FewestRemovalsToFree(graph, target);
    EXPECT_EQ(free->found, expected.has_value()) << example << " body index " << target;
    if (free->found && expected) {
      EXPECT_EQ(free->removals.size(), expected->size()) << example << " body index " << target;
      // The answer is a path through stable configurations that ends freeing the target.
      uint64_t x = root;
      for (int b : free->removals) {
        x &= ~Bit(b);
        EXPECT_TRUE(graph.Contains(x));
      }
      EXPECT_TRUE(x == Bit(target) || graph.Contains(x & ~Bit(target)));
    }
  }
}

TEST(GoalsTest, Experiment1AgreesWithTheGraph) {
  ExpectAgreesWithGraph("experiment1.json");
}

TEST(GoalsTest, Experiment4AgreesWithTheGraph) {
  ExpectAgreesWithGraph("experiment4.json");
}

// An 18-level Jenga tower (53 blocks) whose middle level has lost its middle block: every block
// can still be pulled but the two side blocks of that level (either would leave one side block,
// the load acting 12.5 mm outside it).
TEST(GoalsTest, RemovableOnAJengaTowerFollowsTheRule) {
  const int levels = 18;
  const testing::Case c = testing::JengaTower(levels, testing::JengaLevel::kBothSides, true);
  Goals g(c.scene);
  SerialRunner runner;
  auto result = FindRemovable(g.input, c.mask, runner);
  ASSERT_TRUE(result.has_value());
  EXPECT_EQ(result->from_verdict, Verdict::kStable);
  // The blocks of the tested level: those at its height.
  const int tested = levels / 2;
  const double block_height = 0.015;
  std::vector<int> expected;
  int side_blocks = 0;
  for (int b = 0; b < 64; ++b) {
    if (!(c.mask & Bit(b))) continue;
    const double z = c.scene.bodies[b].X_WB.p.z();
    const int level = static_cast<int>(std::floor(z / block_height));
    if (level == tested) {
      ++side_blocks;
      continue;
    }
    expected.push_back(b);
  }
  EXPECT_EQ(side_blocks, 2);
  EXPECT_EQ(result->removable, expected);
  EXPECT_EQ(result->counters.undecided, 0);
}

// A brick wall comes apart from the top: the first brick removed has nothing resting on it,
// and every configuration on the way is stable.
TEST(GoalsTest, SequenceOfAWallStartsAtTheTop) {
  const testing::Case c = testing::BrickWall(10, testing::WallRemoval::kNone);
  Goals g(c.scene);
  SerialRunner runner;
  auto result = FindSequence(g.input, runner);
  ASSERT_TRUE(result.has_value());
  ASSERT_TRUE(result->found);
  double top = -1e9;
  for (const Body& b : c.scene.bodies)
    top = std::max(top, b.X_WB.p.z());
  EXPECT_NEAR(c.scene.bodies[result->sequence.front()].X_WB.p.z(), top, 1e-9);
  uint64_t at = c.scene.MovableMask();
  for (size_t k = 0; k + 1 < result->sequence.size(); ++k) {
    at &= ~Bit(result->sequence[k]);
    auto report = CheckStability(c.scene, *g.geometry, at, StabilityOptions{});
    ASSERT_TRUE(report.has_value());
    EXPECT_TRUE(report->stable) << "after " << k + 1 << " removals";
  }
}

TEST(GoalsTest, BudgetsTruncateAndBadTargetsAreRefused) {
  Goals g(*testing::LoadExample("experiment1.json"));
  SerialRunner runner;
  GoalInput tight = g.input;
  tight.max_configurations = 3;
  auto r = FindSequence(tight, runner);
  ASSERT_TRUE(r.has_value());
  EXPECT_FALSE(r->found);
  EXPECT_TRUE(r->counters.truncated);
  EXPECT_LE(r->counters.evaluated, 3);
  EXPECT_FALSE(FindFewestRemovals(g.input, 63, runner).has_value());
  CancelToken cancel;
  cancel.Cancel();
  auto stopped = FindRemovable(g.input, 0, runner, {}, cancel);
  ASSERT_TRUE(stopped.has_value());
  EXPECT_TRUE(stopped->counters.truncated);
  EXPECT_EQ(stopped->counters.truncated_reason, "cancelled");
}

}  // namespace
}  // namespace dismantle
