// Tests of BuildContactGraph and Clusters: stacks, separated stacks, fixed bodies, tolerances,
// spheres, compounds, timing, and the assembled ASAP beam scene.

#include "core/geometry/contact_graph.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

const std::string kAsapDir = std::string(DISMANTLE_SHARED_DATA_DIR) + "/asap_beam_assembly";

uint64_t Bit(int i) {
  return uint64_t{1} << i;
}

Body MakeBox(const Eigen::Vector3d& p, const Eigen::Vector3d& size = Eigen::Vector3d::Constant(0.1),
             bool fixed = false) {
  Body body;
  body.shape = BoxShape{size};
  body.X_WB.p = p;
  body.fixed = fixed;
  return body;
}

Scene SceneOf(std::vector<Body> bodies) {
  Scene scene;
  for (size_t i = 0; i < bodies.size(); ++i)
    bodies[i].id = static_cast<int>(i);
  scene.bodies = std::move(bodies);
  return scene;
}

std::vector<std::pair<int, int>> PairsOf(const ContactGraph& graph) {
  std::vector<std::pair<int, int>> out;
  for (const ContactPair& p : graph.pairs)
    out.emplace_back(p.a, p.b);
  return out;
}

// Three stacked boxes form a chain; only the bottom one is on the ground.
TEST(ContactGraphTest, StackIsAChain) {
  const Scene scene =
      SceneOf({MakeBox({0, 0, 0.05}), MakeBox({0, 0, 0.15}), MakeBox({0.01, 0, 0.25})});
  auto dut = BuildContactGraph(scene);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  EXPECT_EQ(PairsOf(*dut), (std::vector<std::pair<int, int>>{{0, 1}, {1, 2}}));
  EXPECT_EQ(dut->adjacency, (std::vector<uint64_t>{Bit(1), Bit(0) | Bit(2), Bit(1)}));
  EXPECT_EQ(dut->on_ground, Bit(0));
  for (const ContactPair& p : dut->pairs)
    EXPECT_NEAR(p.distance, 0.0, 1e-6);
  EXPECT_EQ(Clusters(*dut, scene.MovableMask()), (std::vector<uint64_t>{0b111}));
  // Without the middle box the configuration falls apart into two clusters.
  EXPECT_EQ(Clusters(*dut, 0b101), (std::vector<uint64_t>{0b001, 0b100}));
}

// Two stacks far apart are two clusters; a disabled ground touches nothing.
TEST(ContactGraphTest, SeparateStacksAreTwoClusters) {
  Scene scene = SceneOf(
      {MakeBox({0, 0, 0.05}), MakeBox({1, 0, 0.05}), MakeBox({0, 0, 0.15}), MakeBox({1, 0, 0.15})});
  auto dut = BuildContactGraph(scene);
  ASSERT_TRUE(dut.has_value());
  EXPECT_EQ(Clusters(*dut, scene.MovableMask()), (std::vector<uint64_t>{0b0101, 0b1010}));
  EXPECT_EQ(dut->on_ground, 0b0011u);
  scene.ground.enabled = false;
  auto no_ground = BuildContactGraph(scene);
  ASSERT_TRUE(no_ground.has_value());
  EXPECT_EQ(no_ground->on_ground, 0u);
}

// A fixed body touching two boxes is in their adjacency but does not join them.
TEST(ContactGraphTest, FixedBodyDoesNotConnect) {
  const Scene scene =
      SceneOf({MakeBox({0, 0, 0.05}), MakeBox({0.1, 0, 0.05}, {0.1, 0.1, 0.1}, true),
               MakeBox({0.2, 0, 0.05})});
  auto dut = BuildContactGraph(scene);
  ASSERT_TRUE(dut.has_value());
  EXPECT_EQ(PairsOf(*dut), (std::vector<std::pair<int, int>>{{0, 1}, {1, 2}}));
  EXPECT_EQ(scene.MovableMask(), 0b101u);
  EXPECT_EQ(Clusters(*dut, scene.MovableMask()), (std::vector<uint64_t>{0b001, 0b100}));
  // Even a mask that names the fixed body keeps it out of every cluster.
  EXPECT_EQ(dut->fixed, 0b010u);
  EXPECT_EQ(Clusters(*dut, 0b111), (std::vector<uint64_t>{0b001, 0b100}));
}

// Boxes 1 mm apart are not in contact at a 0.5 mm tolerance, and are at 2 mm.
TEST(ContactGraphTest, GapAgainstTolerance) {
  const Scene scene = SceneOf({MakeBox({0, 0, 0.05}), MakeBox({0.101, 0, 0.05})});
  auto tight = BuildContactGraph(scene, ContactGraphOptions{0.5e-3});
  ASSERT_TRUE(tight.has_value());
  EXPECT_TRUE(tight->pairs.empty());
  EXPECT_EQ(tight->adjacency, (std::vector<uint64_t>{0, 0}));
  auto loose = BuildContactGraph(scene, ContactGraphOptions{2e-3});
  ASSERT_TRUE(loose.has_value());
  ASSERT_EQ(loose->pairs.size(), 1u);
  EXPECT_NEAR(loose->pairs[0].distance, 1e-3, 1e-6);
  EXPECT_NEAR(loose->pairs[0].p_Wa.x(), 0.05, 1e-6);
  EXPECT_NEAR(loose->pairs[0].p_Wb.x(), 0.051, 1e-6);
  // The automatic tolerance is 1e-3 of the median size (1e-4 m here): 1 mm is apart.
  auto automatic = BuildContactGraph(scene);
  ASSERT_TRUE(automatic.has_value());
  EXPECT_TRUE(automatic->pairs.empty());
}

// A sphere resting on a box touches it at the top face; overlap gives a negative distance.
TEST(ContactGraphTest, SphereOnBox) {
  Body sphere;
  sphere.shape = SphereShape{0.05};
  sphere.X_WB.p = Eigen::Vector3d(0.01, 0, 0.15);
  Scene scene = SceneOf({MakeBox({0, 0, 0.05}), sphere});
  auto dut = BuildContactGraph(scene);
  ASSERT_TRUE(dut.has_value());
  ASSERT_EQ(dut->pairs.size(), 1u);
  EXPECT_NEAR(dut->pairs[0].distance, 0.0, 1e-6);
  EXPECT_NEAR(dut->pairs[0].p_Wb.z(), 0.1, 1e-5);
  EXPECT_NEAR(dut->pairs[0].p_Wb.x(), 0.01, 1e-5);
  EXPECT_EQ(dut->on_ground, Bit(0));
  scene.bodies[1].X_WB.p.z() = 0.148;
  auto overlap = BuildContactGraph(scene);
  ASSERT_TRUE(overlap.has_value());
  ASSERT_EQ(overlap->pairs.size(), 1u);
  EXPECT_NEAR(overlap->pairs[0].distance, -0.002, 1e-4);
}

// A compound body touches through any of its parts; a lying cylinder's lowest point is its side.
TEST(ContactGraphTest, CompoundAndCylinder) {
  Body l_shape;
  l_shape.shape = CompoundShape{
      {CompoundPart{BoxShape{Eigen::Vector3d(0.3, 0.1, 0.1)}, Pose{}},
       CompoundPart{BoxShape{Eigen::Vector3d(0.1, 0.1, 0.2)},
                    Pose{Eigen::Vector3d(0.1, 0, 0.15), Eigen::Quaterniond::Identity()}}}};
  l_shape.X_WB.p = Eigen::Vector3d(0, 0, 0.05);
  Body cylinder;
  cylinder.shape = CylinderShape{0.05, 0.3};
  cylinder.X_WB.p = Eigen::Vector3d(0.2, 0, 0.3);
  cylinder.X_WB.q = QuaternionFromRpy(M_PI / 2, 0, 0);
  const Scene scene = SceneOf({l_shape, cylinder});
  auto dut = BuildContactGraph(scene);
  ASSERT_TRUE(dut.has_value());
  EXPECT_EQ(PairsOf(*dut), (std::vector<std::pair<int, int>>{{0, 1}}));
  EXPECT_EQ(dut->on_ground, Bit(0));
}

// 64 boxes in a 4x4x4 grid of touching boxes: every face neighbour is a pair (the time is printed;
// bench/geometry_stats measures it).
TEST(ContactGraphTest, SixtyFourBoxesAreFast) {
  std::vector<Body> bodies;
  for (int i = 0; i < 64; ++i) {
    bodies.push_back(MakeBox({0.1 * (i % 4), 0.1 * ((i / 4) % 4), 0.05 + 0.1 * (i / 16)}));
  }
  const Scene scene = SceneOf(std::move(bodies));
  const auto start = std::chrono::steady_clock::now();
  auto dut = BuildContactGraph(scene);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(dut.has_value());
  std::printf("64 boxes: %zu pairs in %.2f ms\n", dut->pairs.size(), ms);
  // Face neighbours only: 3 * 4 * 4 * 3 = 144 (edge and corner neighbours touch too in exact
  // arithmetic; they are at distance 0 along an edge).
  EXPECT_GE(dut->pairs.size(), 144u);
  EXPECT_EQ(dut->on_ground, 0xFFFFu);
  EXPECT_EQ(Clusters(*dut, scene.MovableMask()).size(), 1u);
}

// The assembled ASAP beam scene: the top beams sit on the posts, the posts in the base.
TEST(ContactGraphTest, AsapBeamAssembly) {
  const std::vector<int> parts = {0, 1, 2, 3, 6};
  std::vector<Body> bodies;
  for (int part : parts) {
    Body body;
    MeshShape mesh;
    mesh.file = std::to_string(part) + ".obj";
    mesh.mesh = *testing::LoadMeshFile(kAsapDir + "/" + mesh.file);
    body.shape = mesh;
    body.X_WB = testing::AsapAssembledPose(part);
    bodies.push_back(std::move(body));
  }
  Scene scene = SceneOf(std::move(bodies));
  // The ground at the base's lowest point.
  double base_lowest = 1e300;
  for (const Eigen::Vector3d& v : std::get<MeshShape>(scene.bodies[4].shape).mesh->vertices) {
    base_lowest = std::min(base_lowest, (scene.bodies[4].X_WB * v).z());
  }
  scene.ground.height = base_lowest;
  const auto start = std::chrono::steady_clock::now();
  auto dut = BuildContactGraph(scene);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  std::printf("ASAP beam: %.1f ms, on_ground 0x%llx\n", ms,
              static_cast<unsigned long long>(dut->on_ground));
  for (const ContactPair& p : dut->pairs) {
    std::printf("  %d-%d distance %.3g\n", parts[p.a], parts[p.b], p.distance);
  }
  // Body indices 0..4 are parts 0, 1, 2, 3, 6.
  EXPECT_EQ(PairsOf(*dut), (std::vector<std::pair<int, int>>{{0, 2}, {1, 3}, {2, 4}, {3, 4}}));
  EXPECT_TRUE(dut->on_ground & Bit(4));
  EXPECT_FALSE(dut->on_ground & (Bit(0) | Bit(1)));
  EXPECT_EQ(Clusters(*dut, scene.MovableMask()).size(), 1u);
}

}  // namespace
}  // namespace dismantle
