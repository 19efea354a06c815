// Algorithm 1 on real stability checks: Table I experiment 3 rebuilt exactly, optimization
// counters, determinism under D, budgets and cancellation.
#include "core/graph/graph_builder.h"

#include <atomic>
#include <bit>
#include <chrono>
#include <functional>
#include <map>
#include <thread>

#include <gtest/gtest.h>

#include "core/geometry/body_geometry.h"
#include "core/geometry/contact_graph.h"
#include "core/graph/graph_queries.h"
#include "core/physics/stability.h"
#include "server/thread_pool.h"
#include "tests/support/scene_families.h"
#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

// A scene made ready for planning: geometry, contacts, demonstrations as indices.
struct Planner {
  Scene scene;
  std::shared_ptr<const SceneGeometry> geometry;
  ContactGraph contacts;
  PlanInput input;
  std::atomic<int> checks{0};

  explicit Planner(Scene s) : scene(std::move(s)) {
    geometry = *BuildSceneGeometry(scene);
    contacts = *BuildContactGraph(scene);
    input.root = scene.MovableMask();
    input.demonstrations = scene.DemonstrationIndices();
    input.contact_graph = &contacts;
  }

  Result<PlanResult> Plan(const std::string& opt, TaskRunner& runner, PlanOptions options = {},
                          const CancelToken& cancel = CancelToken()) {
    options.optimizations = *ParseOptimizations(opt, "opt");
    StabilityFn fn = [this](uint64_t mask, const CancelToken& token) -> Result<Verdict> {
      ++checks;
      auto report = CheckStability(scene, *geometry, mask, StabilityOptions{}, token);
      if (!report) return tl::unexpected(report.error());
      return report->verdict;
    };
    return BuildDisassemblyGraph(input, fn, options, runner, {}, cancel);
  }
};

std::vector<uint64_t> Masks(const DisassemblyGraph& graph) {
  std::vector<uint64_t> out;
  for (const GraphNode& n : graph.nodes())
    out.push_back(n.mask);
  std::sort(out.begin(), out.end());
  return out;
}

// Experiment 3: nine isolated objects, the paper's four demonstrations. 511 stable
// configurations and 9! sequences under every optimization; 511 simulations without
// optimizations, 479 with A, 9 with C, and B as the rule is written (R is empty: 1).
TEST(GraphBuilderTest, Experiment3MatchesTableOne) {
  auto scene = testing::LoadExample("experiment3.json");
  ASSERT_TRUE(scene.has_value()) << scene.error().ToString();
  Planner dut(*scene);
  SerialRunner serial;
  ThreadRunner threads(2);
  auto none = dut.Plan("none", serial);
  ASSERT_TRUE(none.has_value()) << none.error().ToString();
  EXPECT_EQ(none->counters.stable_configurations, 511);
  EXPECT_EQ(none->counters.sequences, "362880");
  EXPECT_EQ(none->counters.attempts, 511);
  EXPECT_EQ(none->counters.fully_simulated, 511);
  EXPECT_FALSE(none->counters.truncated);
  EXPECT_EQ(none->root_clusters.size(), 9u);
  const std::vector<uint64_t> expected = Masks(none->graph);

  struct Row {
    const char* opt;
    int64_t max_attempts;
  };
  // Upper bounds are the paper's figures (B: 128, C: 9, A+B: 123, A+B+D: 9); A, B and C are
  // determined by the structure.
  std::map<std::string, PlanCounters> counters;
  for (Row row : {Row{"A", 479}, Row{"B", 128}, Row{"A+B", 123}, Row{"C", 9}, Row{"D", 9},
                  Row{"A+B+D", 9}, Row{"A+B+C+D", 9}}) {
    auto plan = dut.Plan(row.opt, threads);
    ASSERT_TRUE(plan.has_value()) << row.opt << ": " << plan.error().ToString();
    EXPECT_EQ(plan->counters.stable_configurations, 511) << row.opt;
    EXPECT_EQ(plan->counters.sequences, "362880") << row.opt;
    EXPECT_EQ(Masks(plan->graph), expected) << row.opt;
    EXPECT_LE(plan->counters.attempts, row.max_attempts) << row.opt;
    counters[row.opt] = plan->counters;
  }
  EXPECT_EQ(counters["A"].attempts, 479);  // 32 distinct prefixes known
  EXPECT_EQ(counters["A"].decided_by_a, 32);
  EXPECT_EQ(counters["C"].attempts, 9);  // one per single-body cluster
  EXPECT_EQ(counters["B"].attempts, 1);  // R is empty: every child of a stable node is stable
  EXPECT_EQ(counters["B"].decided_by_b, 510);
}

// A tower: only the top can come off, so one sequence; the graph is a chain.
TEST(GraphBuilderTest, TowerIsAChain) {
  Scene scene;
  for (int i = 0; i < 3; ++i) {
    scene.bodies.push_back(testing::MakeBox(i + 1, Eigen::Vector3d(0.1, 0.1, 0.1),
                                            Eigen::Vector3d(0, 0, 0.05 + 0.1 * i)));
  }
  // A wide plank across two posts: removing a post drops it.
  Planner dut(scene);
  SerialRunner serial;
  auto plan = dut.Plan("none", serial);
  ASSERT_TRUE(plan.has_value());
  // Removing a lower box of a tower leaves the upper ones in the air: unstable.
  EXPECT_EQ(plan->counters.stable_configurations, 3);
  EXPECT_EQ(plan->counters.sequences, "1");
  EXPECT_TRUE(plan->graph.Contains(0b011));
  EXPECT_TRUE(plan->graph.Contains(0b001));
}

// With D the same graph comes out whatever the thread count.
TEST(GraphBuilderTest, ParallelPlanIsDeterministic) {
  Scene scene = testing::PlankOnSupports(0).scene;
  Planner dut(scene);
  SerialRunner serial;
  ThreadRunner threads(2);
  auto one = dut.Plan("D", serial);
  auto two = dut.Plan("D", threads);
  ASSERT_TRUE(one && two);
  EXPECT_EQ(Masks(one->graph), Masks(two->graph));
  EXPECT_EQ(one->counters.attempts, two->counters.attempts);
  EXPECT_EQ(one->counters.sequences, two->counters.sequences);
}

// A configuration budget ends the plan truncated, promptly, with what was found.
TEST(GraphBuilderTest, BudgetTruncates) {
  auto scene = testing::LoadExample("experiment3.json");
  ASSERT_TRUE(scene.has_value());
  Planner dut(*scene);
  SerialRunner serial;
  PlanOptions options;
  options.max_configurations = 20;
  auto plan = dut.Plan("C", serial, options);
  ASSERT_TRUE(plan.has_value());
  EXPECT_TRUE(plan->counters.truncated);
  EXPECT_NE(plan->counters.truncated_reason.find("budget"), std::string::npos);
  EXPECT_LE(plan->counters.evaluated, 20);
  EXPECT_GE(plan->counters.stable_configurations, 1);
}

// Cancelling stops the plan at once and reports it as truncated by cancellation; a time limit
// does the same.
TEST(GraphBuilderTest, CancelAndTimeLimitTruncate) {
  auto scene = testing::LoadExample("experiment3.json");
  ASSERT_TRUE(scene.has_value());
  Planner dut(*scene);
  SerialRunner serial;
  CancelToken cancel;
  std::thread canceller([cancel] {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    cancel.Cancel();
  });
  const auto start = std::chrono::steady_clock::now();
  auto plan = dut.Plan("none", serial, {}, cancel);
  canceller.join();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(plan.has_value());
  EXPECT_TRUE(plan->counters.truncated);
  EXPECT_EQ(plan->counters.truncated_reason, "cancelled");
  EXPECT_LT(seconds, 1.5);

  PlanOptions limited;
  limited.time_limit_s = 0.3;
  auto timed = dut.Plan("none", serial, limited);
  ASSERT_TRUE(timed.has_value());
  EXPECT_TRUE(timed->counters.truncated);
  EXPECT_NE(timed->counters.truncated_reason.find("time limit"), std::string::npos);
}

// Thirty bodies in six separate stacks of five: with C each distinct sub-stack is simulated
// once, and the 46655 stable configurations and 30!/(5!)^6 sequences (past 2^64) come out in
// seconds.
TEST(GraphBuilderTest, ThirtyBodiesInSixStacksPlanWithClusters) {
  auto scene = testing::LoadExample("six_stacks.json");
  ASSERT_TRUE(scene.has_value()) << scene.error().ToString();
  Planner dut(*scene);
  ThreadRunner threads(2);
  auto plan = dut.Plan("C", threads);
  ASSERT_TRUE(plan.has_value());
  EXPECT_FALSE(plan->counters.truncated);
  EXPECT_EQ(plan->counters.stable_configurations, 46655);  // 6^6 - 1
  EXPECT_EQ(plan->counters.sequences, "88832646059788350720");
  EXPECT_LE(plan->counters.attempts, 90);  // intervals of each stack, memoised across stacks
  EXPECT_EQ(plan->root_clusters.size(), 6u);
  EXPECT_LT(plan->counters.wall_seconds, 60.0);
}

// Bad demonstrations are rejected by pointer.
// Undecided checks (the simulation could not be carried through) are not stable: they are left
// out of the graph, counted and listed. With C, a configuration is unstable if any cluster falls,
// else undecided if any cluster is. Verdicts come from a table here, not from simulation.
TEST(GraphBuilderTest, UndecidedConfigurationsAreCountedAndLeftOut) {
  auto scene = testing::LoadExample("experiment3.json");  // nine isolated objects
  ASSERT_TRUE(scene.has_value()) << scene.error().ToString();
  Planner dut(*scene);
  const uint64_t root = dut.input.root;
  ASSERT_EQ(root, 0x1ffu);
  SerialRunner serial;
  auto plan = [&](const std::string& opt, std::function<Verdict(uint64_t)> table) {
    PlanOptions options;
    options.optimizations = *ParseOptimizations(opt, "opt");
    StabilityFn fn = [&table](uint64_t mask, const CancelToken&) -> Result<Verdict> {
      return table(mask);
    };
    return BuildDisassemblyGraph(dut.input, fn, options, serial);
  };

  // Without optimizations: one undecided configuration one level down.
  const uint64_t hole = root & ~uint64_t{1};
  auto none = plan("none", [&](uint64_t m) {
    return m == hole ? Verdict::kUndecided : Verdict::kStable;
  });
  ASSERT_TRUE(none.has_value());
  EXPECT_EQ(none->counters.undecided, 1);
  EXPECT_EQ(none->counters.undecided_configurations, std::vector<uint64_t>{hole});
  EXPECT_FALSE(none->graph.Contains(hole));
  EXPECT_EQ(none->counters.stable_configurations, 511 - 1);
  EXPECT_EQ(none->counters.fully_simulated, 510);

  // With C: the cluster of body 0 undecided makes the 256 configurations that hold it undecided.
  auto undecided = plan("C", [&](uint64_t m) {
    return m == 1 ? Verdict::kUndecided : Verdict::kStable;
  });
  ASSERT_TRUE(undecided.has_value());
  EXPECT_EQ(undecided->counters.undecided, 1);  // the root: nothing below it is reached
  EXPECT_EQ(undecided->counters.undecided_configurations, std::vector<uint64_t>{root});
  EXPECT_EQ(undecided->counters.stable_configurations, 0);

  // A cluster that falls wins over one that is undecided.
  auto falls = plan("C", [&](uint64_t m) {
    return m == 1 ? Verdict::kUndecided : m == 2 ? Verdict::kUnstable : Verdict::kStable;
  });
  ASSERT_TRUE(falls.has_value());
  EXPECT_EQ(falls->counters.undecided, 0);
  EXPECT_TRUE(falls->counters.undecided_configurations.empty());
  EXPECT_EQ(falls->counters.stable_configurations, 0);

  // The list is capped; the count is not.
  auto many = plan("none", [&](uint64_t m) {
    return std::popcount(m) == 5 ? Verdict::kUndecided : Verdict::kStable;
  });
  ASSERT_TRUE(many.has_value());
  EXPECT_EQ(many->counters.undecided, 126);  // C(9, 5) at level 4, and nothing below them
  EXPECT_EQ(many->counters.undecided_configurations.size(), PlanCounters::kMaxListedUndecided);
}

TEST(GraphBuilderTest, RejectsBadDemonstrations) {
  Planner dut(testing::PlankOnSupports(0).scene);
  dut.input.demonstrations = {{0, 1, 1}};
  SerialRunner serial;
  auto plan = dut.Plan("A", serial);
  ASSERT_FALSE(plan.has_value());
  ASSERT_EQ(plan.error().violations.size(), 1u);
  EXPECT_EQ(plan.error().violations[0].pointer, "/demonstrations/0/2");
}

}  // namespace
}  // namespace dismantle
