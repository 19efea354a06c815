// Soundness of the static-equilibrium certificate: wherever it proves a configuration unstable,
// the simulation (with the certificate off) finds it unstable too, over every scene family with
// analytic truth and every configuration Algorithm 1 checks on the Table I scenes. Prints how
// many unstable configurations the certificate catches per family.
#include <cstdio>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/geometry/body_geometry.h"
#include "core/geometry/contact_graph.h"
#include "core/graph/graph_builder.h"
#include "core/physics/body_model.h"
#include "core/physics/islands.h"
#include "core/physics/stability.h"
#include "core/physics/statics.h"
#include "server/thread_pool.h"
#include "tests/support/scene_families.h"
#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

using testing::Case;

// As in stability.cc: bodies whose world boxes are this close (x reference length) touch.
constexpr double kTouchFraction = 1e-3;

StabilityOptions SimulationOnly() {
  StabilityOptions options;
  options.statics_certificate = 0;
  return options;
}

// The certificate as the check runs it: one program per island; true if one is infeasible.
bool ProvedUnstable(const Scene& scene, const SceneGeometry& geometry, uint64_t mask) {
  const StabilityOptions options;
  const std::vector<BodyModel> bodies = MakeBodyModels(scene, geometry, mask, options);
  std::vector<uint64_t> islands =
      Islands(bodies, GivenPoses(bodies), kTouchFraction * ReferenceLength(geometry));
  if (islands.size() <= 1) islands = {mask};
  for (uint64_t island : islands) {
    auto dut = CheckStatics(scene, geometry, island, options);
    EXPECT_TRUE(dut.has_value());
    if (!dut) return false;
    EXPECT_NE(dut->outcome, StaticsOutcome::kUndecided) << dut->detail;
    if (dut->outcome == StaticsOutcome::kInfeasible) return true;
  }
  return false;
}

struct Tally {
  int cases = 0, unstable = 0, caught = 0;
};

void Print(const std::map<std::string, Tally>& tallies) {
  std::printf("| family | cases | unstable | caught by statics |\n|---|---|---|---|\n");
  for (const auto& [family, t] : tallies)
    std::printf("| %s | %d | %d | %d |\n", family.c_str(), t.cases, t.unstable, t.caught);
}

// Every case of the families (300 random towers, 30 metre-scale ones, the hand-made cases and
// the packed structures): an infeasible program is a fall for the simulation and for the
// analytic truth.
TEST(StaticsSoundnessTest, NeverContradictsTheSimulationOnTheFamilies) {
  std::vector<Case> cases = testing::AllCases(300, 1, 30);
  for (Case& c : testing::PackedCases(18))
    cases.push_back(std::move(c));
  std::map<std::string, Tally> tallies;
  int caught = 0;
  for (const Case& c : cases) {
    auto geometry = BuildSceneGeometry(c.scene);
    ASSERT_TRUE(geometry.has_value());
    Tally& t = tallies[c.family];
    ++t.cases;
    t.unstable += !c.expected_stable;
    if (!ProvedUnstable(c.scene, **geometry, c.mask)) continue;
    ++t.caught;
    ++caught;
    EXPECT_FALSE(c.expected_stable) << c.family << " " << c.name << ": analytic truth is stable";
    auto simulated = CheckStability(c.scene, **geometry, c.mask, SimulationOnly());
    ASSERT_TRUE(simulated.has_value());
    EXPECT_NE(simulated->verdict, Verdict::kStable)
        << c.family << " " << c.name << ": the simulation finds it stable";
  }
  Print(tallies);
  // The certificate must be worth its cost: it catches most falls of the random towers.
  EXPECT_GT(tallies["random_tower"].caught, tallies["random_tower"].unstable / 2);
  EXPECT_GT(caught, 0);
}

// Every configuration Algorithm 1 checks on the Table I scenes (no optimization, so all of
// them): where the certificate decides, the simulation agrees.
TEST(StaticsSoundnessTest, NeverContradictsTheSimulationOnTableI) {
  ThreadRunner runner(2);
  std::map<std::string, Tally> tallies;
  for (int e = 1; e <= 4; ++e) {
    const std::string name = "experiment" + std::to_string(e);
    auto scene =
        testing::LoadSceneFile(std::string(DISMANTLE_SOURCE_DIR) + "/examples/" + name + ".json");
    ASSERT_TRUE(scene.has_value());
    auto geometry = BuildSceneGeometry(*scene);
    auto contacts = BuildContactGraph(*scene);
    ASSERT_TRUE(geometry.has_value() && contacts.has_value());
    PlanInput input;
    input.root = scene->MovableMask();
    input.demonstrations = scene->DemonstrationIndices();
    input.contact_graph = &*contacts;
    std::mutex mutex;
    Tally& t = tallies[name];
    std::vector<uint64_t> contradicted;
    const Scene& model = *scene;
    const SceneGeometry& shapes = **geometry;
    StabilityFn fn = [&](uint64_t mask, const CancelToken& token) -> Result<Verdict> {
      auto report = CheckStability(model, shapes, mask, StabilityOptions{}, token);
      if (!report) return tl::unexpected(report.error());
      bool wrong = false;
      if (report->decided_by_statics) {
        auto simulated = CheckStability(model, shapes, mask, SimulationOnly(), token);
        if (!simulated) return tl::unexpected(simulated.error());
        wrong = simulated->verdict == Verdict::kStable;
      }
      std::lock_guard<std::mutex> lock(mutex);
      ++t.cases;
      t.unstable += report->verdict == Verdict::kUnstable;
      t.caught += report->decided_by_statics;
      if (wrong) contradicted.push_back(mask);
      return report->verdict;
    };
    PlanOptions options;
    options.optimizations = *ParseOptimizations("none", "opt");
    auto plan = BuildDisassemblyGraph(input, fn, options, runner);
    ASSERT_TRUE(plan.has_value()) << plan.error().ToString();
    for (uint64_t mask : contradicted)
      ADD_FAILURE() << name << " configuration " << mask << ": stable, yet no static equilibrium";
  }
  Print(tallies);
}

}  // namespace
}  // namespace dismantle
