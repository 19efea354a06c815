// The bodies of a check: who is present, stiffness from the scene's loads, and posing.
#include "core/physics/body_model.h"

#include <vector>

#include <gtest/gtest.h>

#include "core/physics/contact_model.h"
#include "core/physics/islands.h"
#include "core/physics/preload.h"
#include "tests/support/scene_families.h"

namespace dismantle {
namespace {

using Eigen::Vector3d;

// Two stacks of boxes 1 m apart: {1, 2, 3} and {4}; body 5 is fixed.
Scene TwoStacks() {
  Scene scene;
  for (int k = 0; k < 3; ++k)
    scene.bodies.push_back(testing::MakeBox(k + 1, {0.1, 0.1, 0.1}, {0, 0, 0.05 + 0.1 * k}));
  scene.bodies.push_back(testing::MakeBox(4, {0.1, 0.1, 0.1}, {1, 0, 0.05}));
  Body fixed = testing::MakeBox(5, {0.1, 0.1, 0.1}, {-1, 0, 0.05});
  fixed.fixed = true;
  scene.bodies.push_back(fixed);
  return scene;
}

TEST(BodyModelTest, ConfigurationKeepsFixedBodiesAndScalesStiffnessByTheLoad) {
  const Scene scene = TwoStacks();
  const auto geometry = *BuildSceneGeometry(scene);
  const StabilityOptions options;
  const std::vector<BodyModel> bodies = MakeBodyModels(scene, *geometry, 0b0101, options);
  ASSERT_EQ(bodies.size(), 3u);  // bodies 0 and 2 of the mask, and the fixed one
  EXPECT_EQ(bodies[0].scene_index, 0);
  EXPECT_EQ(bodies[1].scene_index, 2);
  EXPECT_TRUE(bodies[2].fixed);
  // The load of a stack is its whole weight, whichever bodies of it are present.
  const std::vector<double> loads = EstimateLoads(scene, *geometry);
  const double box = scene.bodies[0].mass_properties.mass * scene.gravity.norm();
  EXPECT_NEAR(loads[0], 3 * box, 1e-9);
  EXPECT_NEAR(loads[2], 3 * box, 1e-9);
  EXPECT_NEAR(loads[3], box, 1e-9);
  EXPECT_EQ(loads[4], 0.0);
  EXPECT_DOUBLE_EQ(bodies[0].stiffness,
                   std::max(options.min_stiffness, 3 * box / (4 * options.contact_sink)));
}

TEST(BodyModelTest, MovingReposesTheGeometry) {
  const Scene scene = TwoStacks();
  const auto geometry = *BuildSceneGeometry(scene);
  const std::vector<BodyModel> bodies = MakeBodyModels(scene, *geometry, 0b1111, {});
  std::vector<BodyPose> poses = GivenPoses(bodies);
  const auto [lo0, hi0] = WorldBox(bodies[0], poses[0]);
  EXPECT_NEAR(lo0.z(), 0.0, 1e-12);
  EXPECT_NEAR(hi0.z(), 0.1, 1e-12);
  MoveBody(bodies[0], poses[0].R, poses[0].p + Vector3d(0, 0, 0.5), &poses[0]);
  const auto [lo1, hi1] = WorldBox(bodies[0], poses[0]);
  EXPECT_NEAR(lo1.z(), 0.5, 1e-12);
  EXPECT_NEAR(poses[0].center.z(), 0.55, 1e-12);
}

TEST(BodyModelTest, IslandsSplitWhatDoesNotTouch) {
  const Scene scene = TwoStacks();
  const auto geometry = *BuildSceneGeometry(scene);
  const std::vector<BodyModel> bodies = MakeBodyModels(scene, *geometry, 0b1111, {});
  const std::vector<BodyPose> poses = GivenPoses(bodies);
  const std::vector<uint64_t> islands = Islands(bodies, poses, 1e-4);
  ASSERT_EQ(islands.size(), 2u);
  EXPECT_EQ(islands[0], 0b0111u);
  EXPECT_EQ(islands[1], 0b1000u);
  // Without the middle box the stack falls apart into two islands.
  const std::vector<BodyModel> gap = MakeBodyModels(scene, *geometry, 0b0101, {});
  EXPECT_EQ(Islands(gap, GivenPoses(gap), 1e-4).size(), 2u);
  const auto touching = TouchingFree(bodies, poses, 1e-4);
  EXPECT_TRUE(touching[0][1]);
  EXPECT_FALSE(touching[0][2]);
  EXPECT_FALSE(touching[2][3]);
}

TEST(BodyModelTest, PreloadSinksEachLevelOnce) {
  const Scene scene = TwoStacks();
  const auto geometry = *BuildSceneGeometry(scene);
  const std::vector<BodyModel> bodies = MakeBodyModels(scene, *geometry, 0b1111, {});
  const std::vector<double> sinks = PreloadSinks(bodies, GivenPoses(bodies), 1e-5);
  ASSERT_EQ(sinks.size(), 5u);
  EXPECT_DOUBLE_EQ(sinks[0], 1e-5);
  EXPECT_DOUBLE_EQ(sinks[1], 2e-5);
  EXPECT_DOUBLE_EQ(sinks[2], 3e-5);
  EXPECT_DOUBLE_EQ(sinks[3], 1e-5);
  EXPECT_EQ(sinks[4], 0.0);  // fixed
  EXPECT_EQ(PreloadSinks(bodies, GivenPoses(bodies), 0.0), std::vector<double>(5, 0.0));
}

// At the equilibrium sinks the contacts carry every free body: the vertical contact force on
// each (the contact model's, at rest) balances its weight, in the stack of three and alone;
// the sinks grow down the stack by less than a sink per level (the bottom face carries three
// boxes, the top one box).
TEST(BodyModelTest, EquilibriumSinksBalanceEveryWeight) {
  const Scene scene = TwoStacks();
  const auto geometry = *BuildSceneGeometry(scene);
  const StabilityOptions options;
  const std::vector<BodyModel> bodies = MakeBodyModels(scene, *geometry, 0b1111, options);
  const std::vector<BodyPose> given = GivenPoses(bodies);
  const ContactParams params = MakeContactParams(scene, options, ReferenceLength(*geometry));
  const std::vector<double> probe = PreloadSinks(bodies, given, options.contact_sink);
  const std::vector<double> sinks = EquilibriumSinks(bodies, given, params, scene.gravity, probe);
  ASSERT_EQ(sinks.size(), 5u);
  EXPECT_EQ(sinks[4], 0.0);  // fixed
  EXPECT_GT(sinks[1], sinks[0]);
  EXPECT_GT(sinks[2], sinks[1]);
  EXPECT_LT(sinks[2] - sinks[1], sinks[1] - sinks[0]);  // less load higher up, less sink
  std::vector<BodyPose> sunk = given;
  for (size_t k = 0; k < bodies.size(); ++k)
    MoveBody(bodies[k], sunk[k].R, sunk[k].p - Vector3d(0, 0, sinks[k]), &sunk[k]);
  ContactModel contacts(params);
  std::vector<double> up(bodies.size(), 0.0);
  for (size_t i = 0; i < bodies.size(); ++i) {
    for (size_t j = i; j < bodies.size(); ++j) {
      const std::vector<ContactPoint>& points = contacts.Points(bodies, sunk, i, j);
      contacts.Apply(bodies, sunk, i, j, points, [&](size_t k, const Vector3d&, const Vector3d& f) {
        up[k] += f.z();
      });
    }
  }
  for (size_t k = 0; k < 4; ++k) {
    const double weight = bodies[k].mass * scene.gravity.norm();
    EXPECT_NEAR(up[k], weight, 1e-6 * weight) << "body " << k;
  }
  // Gravity off the vertical: the probe is kept.
  EXPECT_EQ(EquilibriumSinks(bodies, given, params, Vector3d(1, 0, -9.81), probe), probe);
}

}  // namespace
}  // namespace dismantle
