// The graph and the goals as core/planning runs them: the counters say how many checks the
// static-equilibrium certificate decided without simulating, and switching the certificate off
// changes no answer; with motions asked, a sequence's removals come with their motions.
#include "core/planning/plan.h"

#include <gtest/gtest.h>

#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

// Only the graph without A, B and C checks every child of a stable configuration.
TEST(PlanTest, ChecksEveryChildOfStableOnlyForTheGraphWithoutABC) {
  PlanRequest request;
  request.optimizations = Optimizations{false, false, false, true};
  EXPECT_TRUE(ChecksEveryChildOfStable(request));
  request.optimizations.c = true;
  EXPECT_FALSE(ChecksEveryChildOfStable(request));
  request.optimizations = Optimizations{false, false, false, false};
  request.goal = PlanGoal::kSequence;
  EXPECT_FALSE(ChecksEveryChildOfStable(request));
}

TEST(PlanTest, CertificateCountsItsChecksAndChangesNoAnswer) {
  const Scene scene = *testing::LoadExample("experiment4.json");
  auto geometry = *BuildSceneGeometry(scene);
  PlanRequest request;
  request.optimizations = Optimizations{};  // none: every configuration is checked
  SerialRunner runner;
  auto with = RunPlan(scene, geometry, {}, request, runner);
  ASSERT_TRUE(with.has_value());
  request.stability.statics_certificate = 0;
  auto without = RunPlan(scene, geometry, {}, request, runner);
  ASSERT_TRUE(without.has_value());
  const PlanCounters& a = with->counters;
  const PlanCounters& b = without->counters;
  EXPECT_EQ(a.stable_configurations, b.stable_configurations);
  EXPECT_EQ(a.sequences, b.sequences);
  EXPECT_EQ(a.attempts, b.attempts);
  EXPECT_GT(a.decided_by_statics, 0);
  EXPECT_LE(a.decided_by_statics, a.attempts - a.fully_simulated);
  EXPECT_EQ(b.decided_by_statics, 0);
}

// The ASAP beam with a motion for every removal: the top beams (0, 1) come out first, then the
// middle ones (2, 3), then the base (6), each straight up; freeing the base takes the four above
// it, and the answer carries their five motions.
TEST(PlanTest, AsapBeamSequenceAndFreeWithMotions) {
  const Scene scene = *testing::LoadExample("asap_beam.json");
  auto geometry = *BuildSceneGeometry(scene);
  PlanRequest request;
  request.goal = PlanGoal::kSequence;
  request.motions = true;
  SerialRunner runner;
  auto sequence = RunSequence(scene, geometry, request, runner);
  ASSERT_TRUE(sequence.has_value()) << sequence.error().ToString();
  ASSERT_TRUE(sequence->found);
  std::vector<int> ids;
  for (int b : sequence->sequence)
    ids.push_back(scene.bodies[b].id);
  ASSERT_EQ(ids.size(), 5u);
  auto rank = [](int id) {
    return id <= 1 ? 0 : id <= 3 ? 1 : 2;
  };  // top, middle, base
  for (size_t k = 1; k < ids.size(); ++k)
    EXPECT_LE(rank(ids[k - 1]), rank(ids[k])) << "removed " << ids[k - 1] << " before " << ids[k];
  ASSERT_TRUE(sequence->motions.complete);
  ASSERT_EQ(sequence->motions.steps.size(), 5u);
  for (size_t k = 0; k < 5; ++k) {
    const RemovalResult& step = sequence->motions.steps[k];
    EXPECT_EQ(step.body, ids[k]);
    EXPECT_TRUE(step.found);
    EXPECT_EQ(step.method, RemovalMethod::kStraight);
    EXPECT_NEAR(step.direction.z(), 1.0, 1e-9) << "body " << step.body;
  }

  request.goal = PlanGoal::kFree;
  request.target = scene.IndexOf(6);
  auto free = RunFree(scene, geometry, request, runner);
  ASSERT_TRUE(free.has_value()) << free.error().ToString();
  ASSERT_TRUE(free->found);
  EXPECT_EQ(free->removals.size(), 4u);
  ASSERT_EQ(free->motions.steps.size(), 5u);
  EXPECT_EQ(free->motions.steps.back().body, 6);
  EXPECT_TRUE(free->motions.complete);
}

// A block shut in a fixed crate, a second block on the lid: every removal has a stable rest, but
// the shut block has no motion. Without motions the sequence exists; with them it does not, and
// the answer says why.
TEST(PlanTest, AMissingMotionIsADeadEndAndSaysSo) {
  auto loaded =
      testing::LoadSceneFile(std::string(DISMANTLE_SOURCE_DIR) + "/tests/web/fixtures/crate.json");
  ASSERT_TRUE(loaded.has_value()) << loaded.error().ToString();
  const Scene scene = *loaded;
  auto geometry = *BuildSceneGeometry(scene);
  PlanRequest request;
  request.goal = PlanGoal::kSequence;
  SerialRunner runner;
  auto without = RunSequence(scene, geometry, request, runner);
  ASSERT_TRUE(without.has_value());
  EXPECT_TRUE(without->found);
  request.motions = true;
  request.motion_time_limit_s = 0.3;  // the RRT cannot get out either; no need to wait for it
  auto with = RunSequence(scene, geometry, request, runner);
  ASSERT_TRUE(with.has_value()) << with.error().ToString();
  EXPECT_FALSE(with->found);
  EXPECT_FALSE(with->counters.truncated);
  EXPECT_GE(with->motions_blocked, 1);
  EXPECT_NE(with->reason.find("had no motion"), std::string::npos) << with->reason;
  request.goal = PlanGoal::kFree;
  request.target = scene.IndexOf(1);
  auto free = RunFree(scene, geometry, request, runner);
  ASSERT_TRUE(free.has_value());
  EXPECT_FALSE(free->found);
  EXPECT_NE(free->reason.find("had no motion"), std::string::npos) << free->reason;
}

// Without motions asked the answers carry none.
TEST(PlanTest, NoMotionsUnlessAsked) {
  const Scene scene = *testing::LoadExample("tower.json");
  auto geometry = *BuildSceneGeometry(scene);
  PlanRequest request;
  request.goal = PlanGoal::kSequence;
  SerialRunner runner;
  auto sequence = RunSequence(scene, geometry, request, runner);
  ASSERT_TRUE(sequence.has_value());
  EXPECT_TRUE(sequence->found);
  EXPECT_TRUE(sequence->motions.steps.empty());
}

}  // namespace
}  // namespace dismantle
