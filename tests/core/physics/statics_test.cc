// The static-equilibrium certificate on hand cases with known statics, its program's shape, and
// its place in the stability check (a proof of instability skips the simulation).
#include "core/physics/statics.h"

#include <gtest/gtest.h>

#include "core/geometry/body_geometry.h"
#include "core/physics/stability.h"
#include "tests/support/scene_families.h"

namespace dismantle {
namespace {

using testing::Case;

StaticsResult Statics(const Case& c) {
  auto geometry = BuildSceneGeometry(c.scene);
  EXPECT_TRUE(geometry.has_value());
  auto dut = CheckStatics(c.scene, **geometry, c.mask, StabilityOptions{});
  EXPECT_TRUE(dut.has_value()) << dut.error().ToString();
  return *dut;
}

Case BoxOnGround() {
  Case c;
  c.scene.bodies.push_back(
      testing::MakeBox(1, Eigen::Vector3d(0.1, 0.2, 0.05), Eigen::Vector3d(0.3, 0, 0.025)));
  c.mask = c.scene.MovableMask();
  return c;
}

// A box resting on the ground is balanced by its four corners.
TEST(StaticsTest, BoxOnTheGroundIsFeasible) {
  const StaticsResult dut = Statics(BoxOnGround());
  EXPECT_EQ(dut.outcome, StaticsOutcome::kFeasible);
  EXPECT_LT(dut.residual, 1e-9);
  EXPECT_EQ(dut.rows, 6);
  EXPECT_EQ(dut.contact_points, 4);
  // 8 pyramid generators per corner, 2 slacks per row.
  EXPECT_EQ(dut.columns, 4 * kFrictionPyramidSides + 2 * 6);
  EXPECT_GT(dut.seconds, 0.0);
}

// A box in the air has nothing to hold it.
TEST(StaticsTest, FloatingBoxIsInfeasible) {
  Case c = BoxOnGround();
  c.scene.bodies[0].X_WB.p.z() += 0.05;
  const StaticsResult dut = Statics(c);
  EXPECT_EQ(dut.outcome, StaticsOutcome::kInfeasible);
  EXPECT_EQ(dut.contact_points, 0);
  ASSERT_EQ(dut.unbalanced.size(), 1u);
  EXPECT_EQ(dut.unbalanced[0], 0);
}

// Without gravity zero forces balance everything.
TEST(StaticsTest, WeightlessIsFeasible) {
  Case c = BoxOnGround();
  c.scene.bodies[0].X_WB.p.z() += 0.05;
  c.scene.gravity = Eigen::Vector3d::Zero();
  EXPECT_EQ(Statics(c).outcome, StaticsOutcome::kFeasible);
}

// A box on a box: its centre of mass over the support is feasible, beyond its edge is not.
TEST(StaticsTest, OverhangBeyondTheSupportEdgeIsInfeasible) {
  EXPECT_EQ(Statics(testing::BoxOnBox(-0.005, false)).outcome, StaticsOutcome::kFeasible);
  const StaticsResult dut = Statics(testing::BoxOnBox(0.005, false));
  EXPECT_EQ(dut.outcome, StaticsOutcome::kInfeasible);
  ASSERT_FALSE(dut.unbalanced.empty());
  EXPECT_EQ(dut.unbalanced.back(), 1);  // the top box, scene index 1
  EXPECT_EQ(Statics(testing::BoxOnBox(0.005, true)).outcome, StaticsOutcome::kInfeasible);
}

// A block squeezed between two fixed walls hangs on friction alone.
TEST(StaticsTest, BlockBetweenWallsNeedsFriction) {
  EXPECT_EQ(Statics(testing::FrictionHeldBlock(0.6)).outcome, StaticsOutcome::kFeasible);
  EXPECT_EQ(Statics(testing::FrictionHeldBlock(0.0)).outcome, StaticsOutcome::kInfeasible);
}

// A box on an incline: below the friction angle it can stick, well above it cannot even with
// the outer pyramid's extra friction (at most 1 / cos(pi / 8) = 1.08 times mu).
TEST(StaticsTest, InclineAboveTheFrictionAngleIsInfeasible) {
  EXPECT_EQ(Statics(testing::BoxOnIncline(0.5)).outcome, StaticsOutcome::kFeasible);
  EXPECT_EQ(Statics(testing::BoxOnIncline(0.9)).outcome, StaticsOutcome::kFeasible);
  EXPECT_EQ(Statics(testing::BoxOnIncline(1.3)).outcome, StaticsOutcome::kInfeasible);
}

// The pyramid circumscribes the cone: a slope of exactly mu (in the pyramid's worst direction)
// is still feasible.
TEST(StaticsTest, PyramidContainsTheCone) {
  EXPECT_EQ(Statics(testing::BoxOnIncline(1.0)).outcome, StaticsOutcome::kFeasible);
}

// The check skips the simulation when the certificate proves a fall, and names the body.
TEST(StaticsTest, CheckStabilityIsDecidedByStatics) {
  const Case c = testing::BoxOnBox(0.01, false);
  auto geometry = BuildSceneGeometry(c.scene);
  ASSERT_TRUE(geometry.has_value());
  auto dut = CheckStability(c.scene, **geometry, c.mask, StabilityOptions{});
  ASSERT_TRUE(dut.has_value());
  EXPECT_EQ(dut->verdict, Verdict::kUnstable);
  EXPECT_TRUE(dut->decided_by_statics);
  EXPECT_EQ(dut->steps, 0);
  EXPECT_EQ(dut->first_mover, 2);
  EXPECT_EQ(dut->statics_programs, 1);
  EXPECT_GT(dut->statics_rows, 0);
  EXPECT_NE(dut->reason.find("no static equilibrium"), std::string::npos) << dut->reason;

  StabilityOptions off;
  off.statics_certificate = 0;
  auto simulated = CheckStability(c.scene, **geometry, c.mask, off);
  ASSERT_TRUE(simulated.has_value());
  EXPECT_EQ(simulated->verdict, Verdict::kUnstable);
  EXPECT_FALSE(simulated->decided_by_statics);
  EXPECT_EQ(simulated->statics_programs, 0);
  EXPECT_GT(simulated->steps, 0);
}

// A feasible configuration is still simulated, and the program's cost is reported.
TEST(StaticsTest, FeasibleConfigurationsAreSimulated) {
  const Case c = testing::BoxOnBox(-0.01, false);
  auto geometry = BuildSceneGeometry(c.scene);
  ASSERT_TRUE(geometry.has_value());
  auto dut = CheckStability(c.scene, **geometry, c.mask, StabilityOptions{});
  ASSERT_TRUE(dut.has_value());
  EXPECT_TRUE(dut->stable);
  EXPECT_FALSE(dut->decided_by_statics);
  EXPECT_GT(dut->steps, 0);
  EXPECT_EQ(dut->statics_programs, 1);
  EXPECT_GT(dut->statics_seconds, 0.0);
}

// The option is 0 or 1.
TEST(StaticsTest, RejectsBadOption) {
  StabilityOptions dut;
  dut.statics_certificate = 2;
  auto ok = dut.Validate("/stability");
  ASSERT_FALSE(ok.has_value());
  EXPECT_EQ(ok.error().violations.at(0).pointer, "/stability/statics_certificate");
}

}  // namespace
}  // namespace dismantle
