// Table I experiments 1-4 rebuilt as real scenes (examples/experiment{1,2,3,4}.json): every
// optimization set of the paper finds exactly the graph found without optimizations (the same
// stable configurations, so the same sequences). This holds only if the scenes honour the
// assumptions of A (every demonstration prefix is stable), B (every support relation is a
// precedence common to all demonstrations) and C (clusters that do not touch do not interact),
// which is what the examples were built for.
#include <algorithm>
#include <atomic>
#include <iterator>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include <gtest/gtest.h>

#include "core/geometry/body_geometry.h"
#include "core/geometry/contact_graph.h"
#include "core/graph/graph_builder.h"
#include "core/graph/task_runner.h"
#include "core/physics/stability.h"
#include "server/thread_pool.h"
#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

// The optimization sets of Table I, plus all four together.
const char* const kOptimizationSets[] = {"A", "B", "A+B", "C", "D", "A+B+D", "A+B+C+D"};

// What one plan found.
struct Outcome {
  std::string opt;
  std::string error;  // empty if the plan ran
  std::vector<uint64_t> masks;
  PlanCounters counters;
  std::vector<uint64_t> root_clusters;
};

// One example made ready for planning. Verdicts are memoised by mask across the plans of the
// example: CheckStability is deterministic, so this changes no verdict, only the test's time
// (the optimized plans ask mostly for configurations the plan without optimizations checked).
struct Example {
  std::string file;
  Scene scene;
  std::shared_ptr<const SceneGeometry> geometry;
  ContactGraph contacts;
  PlanInput input;
  std::mutex mutex;
  std::unordered_map<uint64_t, Verdict> memo;
  std::string load_error;
  std::vector<Outcome> outcomes;  // [0] is "none", then kOptimizationSets in order

  explicit Example(std::string name) : file(std::move(name)) {}

  bool Load() {
    auto loaded = testing::LoadExample(file);
    if (!loaded) {
      load_error = loaded.error().ToString();
      return false;
    }
    scene = *loaded;
    auto geo = BuildSceneGeometry(scene);
    auto graph = BuildContactGraph(scene);
    if (!geo || !graph) {
      load_error = "geometry or contact graph failed";
      return false;
    }
    geometry = *geo;
    contacts = *graph;
    input.root = scene.MovableMask();
    input.contact_graph = &contacts;
    input.demonstrations = scene.DemonstrationIndices();
    return true;
  }

  Result<Verdict> Check(uint64_t mask, const CancelToken& cancel) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      auto it = memo.find(mask);
      if (it != memo.end()) return it->second;
    }
    auto report = CheckStability(scene, *geometry, mask, StabilityOptions{}, cancel);
    if (!report) return tl::unexpected(report.error());
    std::lock_guard<std::mutex> lock(mutex);
    memo[mask] = report->verdict;
    return report->verdict;
  }

  Outcome Plan(const std::string& opt) {
    Outcome out;
    out.opt = opt;
    auto parsed = ParseOptimizations(opt, "opt");
    if (!parsed) {
      out.error = parsed.error().ToString();
      return out;
    }
    PlanOptions options;
    options.optimizations = *parsed;
    StabilityFn fn = [this](uint64_t mask, const CancelToken& cancel) {
      return Check(mask, cancel);
    };
    SerialRunner serial;
    ThreadRunner threads(2);
    TaskRunner& runner = parsed->d ? static_cast<TaskRunner&>(threads) : serial;
    auto plan = BuildDisassemblyGraph(input, fn, options, runner);
    if (!plan) {
      out.error = plan.error().ToString();
      return out;
    }
    for (const GraphNode& n : plan->graph.nodes())
      out.masks.push_back(n.mask);
    std::sort(out.masks.begin(), out.masks.end());
    out.counters = plan->counters;
    out.root_clusters = plan->root_clusters;
    return out;
  }

  void RunAll() {
    if (!Load()) return;
    outcomes.push_back(Plan("none"));
    for (const char* opt : kOptimizationSets)
      outcomes.push_back(Plan(opt));
  }

  // Mask of body ids.
  uint64_t Mask(const std::vector<int>& ids) const {
    uint64_t m = 0;
    for (int id : ids)
      m |= uint64_t{1} << scene.IndexOf(id);
    return m;
  }
};

// The four examples are planned once, two at a time (the plans themselves are serial except
// under D), and the tests below read the outcomes.
class ExamplesAgree : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    examples_ = new std::map<std::string, std::unique_ptr<Example>>();
    const char* files[] = {"experiment1.json", "experiment2.json", "experiment3.json",
                           "experiment4.json"};
    std::vector<Example*> order;
    for (const char* f : files) {
      auto e = std::make_unique<Example>(f);
      order.push_back(e.get());
      (*examples_)[f] = std::move(e);
    }
    std::atomic<size_t> next{0};
    auto worker = [&] {
      for (size_t i = next++; i < order.size(); i = next++)
        order[i]->RunAll();
    };
    std::thread a(worker), b(worker);
    a.join();
    b.join();
  }
  static void TearDownTestSuite() {
    delete examples_;
    examples_ = nullptr;
  }

  // Checks that every optimization set found the graph of "none", with the expected size.
  static void ExpectAgreement(const std::string& file, int64_t stable,
                              const std::string& sequences) {
    const Example& e = *examples_->at(file);
    ASSERT_TRUE(e.load_error.empty()) << e.load_error;
    ASSERT_EQ(e.outcomes.size(), 1 + std::size(kOptimizationSets));
    const Outcome& none = e.outcomes[0];
    ASSERT_TRUE(none.error.empty()) << none.error;
    EXPECT_FALSE(none.counters.truncated) << none.counters.truncated_reason;
    EXPECT_EQ(none.counters.stable_configurations, stable);
    EXPECT_EQ(none.counters.sequences, sequences);
    EXPECT_EQ(static_cast<int64_t>(none.masks.size()), stable);
    EXPECT_EQ(none.counters.attempts, none.counters.evaluated);  // no optimization decides
    for (size_t i = 1; i < e.outcomes.size(); ++i) {
      const Outcome& o = e.outcomes[i];
      ASSERT_TRUE(o.error.empty()) << file << " " << o.opt << ": " << o.error;
      EXPECT_FALSE(o.counters.truncated) << file << " " << o.opt;
      EXPECT_EQ(o.masks, none.masks) << file << " " << o.opt;
      EXPECT_EQ(o.counters.stable_configurations, none.counters.stable_configurations)
          << file << " " << o.opt;
      EXPECT_EQ(o.counters.sequences, none.counters.sequences) << file << " " << o.opt;
      EXPECT_LE(o.counters.attempts, none.counters.attempts) << file << " " << o.opt;
    }
    // A's premise: every prefix of every demonstration is a stable configuration, found by
    // simulation without optimizations.
    for (const std::vector<int>& demo : e.scene.demonstrations) {
      std::vector<int> prefix;
      for (int id : demo) {
        prefix.push_back(id);
        EXPECT_TRUE(std::binary_search(none.masks.begin(), none.masks.end(), e.Mask(prefix)))
            << file << ": demonstration prefix of " << prefix.size() << " bodies is unstable";
      }
    }
  }

  static const Example& Get(const std::string& file) { return *examples_->at(file); }

  static std::map<std::string, std::unique_ptr<Example>>* examples_;
};

std::map<std::string, std::unique_ptr<Example>>* ExamplesAgree::examples_ = nullptr;

// Experiment 1: two plank bridges and a lone block. Three root clusters as in the paper; the
// structure gives the paper's 143 stable configurations and 46200 sequences.
TEST_F(ExamplesAgree, Experiment1) {
  ExpectAgreement("experiment1.json", 143, "46200");
  const Example& e = Get("experiment1.json");
  ASSERT_FALSE(e.outcomes.empty());
  std::vector<uint64_t> clusters = e.outcomes[0].root_clusters;
  std::sort(clusters.begin(), clusters.end());
  std::vector<uint64_t> expected = {e.Mask({1, 2, 3, 4, 5, 6}), e.Mask({7}),
                                    e.Mask({8, 9, 10, 11})};
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(clusters, expected);
}

// Experiment 2: one cluster, split in {3,4,5,6} and {7,8,9,10} once the glass 1 and the plank 2
// are gone.
TEST_F(ExamplesAgree, Experiment2) {
  ExpectAgreement("experiment2.json", 88, "4740");
  const Example& e = Get("experiment2.json");
  ASSERT_FALSE(e.outcomes.empty());
  EXPECT_EQ(e.outcomes[0].root_clusters.size(), 1u);
  std::vector<uint64_t> split = Clusters(e.contacts, e.Mask({3, 4, 5, 6, 7, 8, 9, 10}));
  std::sort(split.begin(), split.end());
  std::vector<uint64_t> expected = {e.Mask({3, 4, 5, 6}), e.Mask({7, 8, 9, 10})};
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(split, expected);
}

// Experiment 3: nine isolated objects; 511 configurations, 9! sequences.
TEST_F(ExamplesAgree, Experiment3) {
  ExpectAgreement("experiment3.json", 511, "362880");
}

// Experiment 4: a log cabin on a pedestal, one cluster in every state; the paper's 14 stable
// configurations and 16 sequences.
TEST_F(ExamplesAgree, Experiment4) {
  ExpectAgreement("experiment4.json", 14, "16");
  const Example& e = Get("experiment4.json");
  ASSERT_FALSE(e.outcomes.empty());
  for (uint64_t mask : e.outcomes[0].masks)
    EXPECT_EQ(Clusters(e.contacts, mask).size(), 1u);
}

}  // namespace
}  // namespace dismantle
