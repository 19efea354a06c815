// The graph as core/planning runs it: the counters say how many checks the static-equilibrium
// certificate decided without simulating, and switching the certificate off changes no answer.
#include "core/planning/plan.h"

#include <gtest/gtest.h>

#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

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

}  // namespace
}  // namespace dismantle
