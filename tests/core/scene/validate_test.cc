#include "core/scene/validate.h"

#include <cmath>
#include <limits>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace dismantle {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::shared_ptr<const TriangleMesh> CubeMesh(double edge) {
  auto mesh = std::make_shared<TriangleMesh>();
  for (int i = 0; i < 8; ++i) {
    mesh->vertices.push_back(
        (Eigen::Vector3d(i & 1, (i >> 1) & 1, (i >> 2) & 1) - Eigen::Vector3d::Constant(0.5)) *
        edge);
  }
  mesh->triangles = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                     {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  return mesh;
}

Body BoxBody(int id, Eigen::Vector3d size = Eigen::Vector3d(0.1, 0.2, 0.3)) {
  Body body;
  body.id = id;
  body.shape = BoxShape{size};
  return body;
}

Scene TwoBoxes() {
  Scene scene;
  scene.bodies = {BoxBody(1), BoxBody(2)};
  scene.bodies[1].X_WB.p = {0, 0, 0.3};
  return scene;
}

std::vector<std::string> Pointers(const Result<Scene>& r) {
  std::vector<std::string> out;
  if (!r) {
    for (const auto& v : r.error().violations)
      out.push_back(v.pointer);
  }
  return out;
}

// Without density or mass a body gets water density, and the default is recorded.
TEST(ValidateSceneTest, DefaultDensityIsWater) {
  Result<Scene> dut = ValidateScene(TwoBoxes());
  ASSERT_TRUE(dut) << dut.error().ToString();
  const Body& b = dut->bodies[0];
  EXPECT_NEAR(b.mass_properties.mass, 1000 * 0.1 * 0.2 * 0.3, 1e-12);
  EXPECT_EQ(b.density, 1000.0);
  EXPECT_NEAR(b.mass_properties.I_Bcm(2, 2), b.mass_properties.mass * (0.01 + 0.04) / 12, 1e-15);
}

// Explicit mass scales the shape's inertia; explicit centre of mass overrides the centroid.
TEST(ValidateSceneTest, ExplicitMassScalesInertia) {
  Scene scene = TwoBoxes();
  scene.bodies[0].mass = 3.0;
  scene.bodies[0].p_BoBcm = Eigen::Vector3d(0.01, 0, 0);
  Result<Scene> dut = ValidateScene(scene);
  ASSERT_TRUE(dut) << dut.error().ToString();
  const MassProperties& mp = dut->bodies[0].mass_properties;
  EXPECT_DOUBLE_EQ(mp.mass, 3.0);
  EXPECT_NEAR(mp.I_Bcm(0, 0), 3.0 * (0.04 + 0.09) / 12, 1e-15);
  EXPECT_EQ(mp.p_BoBcm, Eigen::Vector3d(0.01, 0, 0));
}

// Explicit mass and inertia make an open mesh acceptable.
TEST(ValidateSceneTest, OpenMeshNeedsExplicitInertia) {
  auto open = std::make_shared<TriangleMesh>(*CubeMesh(0.1));
  open->triangles.pop_back();
  Scene scene = TwoBoxes();
  scene.bodies[0].shape = MeshShape{"", "", 1.0, open};
  Result<Scene> rejected = ValidateScene(scene);
  EXPECT_EQ(Pointers(rejected), std::vector<std::string>{"/bodies/0/shape"});
  scene.bodies[0].mass = 1.0;
  scene.bodies[0].inertia = Eigen::Vector3d(0.002, 0.002, 0.002).asDiagonal().toDenseMatrix();
  Result<Scene> dut = ValidateScene(scene);
  ASSERT_TRUE(dut) << dut.error().ToString();
  EXPECT_EQ(dut->bodies[0].mass_properties.I_Bcm(1, 1), 0.002);
  EXPECT_EQ(dut->bodies[0].mass_properties.p_BoBcm, Eigen::Vector3d::Zero());
}

// A referenced mesh's problems are reported at its reference.
TEST(ValidateSceneTest, ReferencedMeshErrorsNameTheReference) {
  auto bad = std::make_shared<TriangleMesh>(*CubeMesh(0.1));
  bad->triangles[3][1] = 99;
  Scene scene = TwoBoxes();
  scene.bodies[1].shape = MeshShape{"abc", "", 1.0, bad};
  Result<Scene> dut = ValidateScene(scene);
  ASSERT_FALSE(dut);
  EXPECT_EQ(Pointers(dut), std::vector<std::string>{"/bodies/1/shape/mesh"});
  EXPECT_NE(dut.error().violations[0].detail.find("triangles/3/1"), std::string::npos);
}

// A compound's mass properties combine the posed parts; overlaps count once per part.
TEST(ValidateSceneTest, CompoundCombinesParts) {
  Scene scene = TwoBoxes();
  CompoundShape compound;
  Pose left, right;
  left.p = {-0.05, 0, 0};
  right.p = {0.05, 0, 0};
  right.q = Eigen::Quaterniond(Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitZ()));
  compound.parts.push_back({BoxShape{{0.1, 0.1, 0.1}}, left});
  compound.parts.push_back({MeshShape{"", "", 1.0, CubeMesh(0.1)}, right});
  scene.bodies[0].shape = compound;
  scene.bodies[0].density = 500.0;
  Result<Scene> dut = ValidateScene(scene);
  ASSERT_TRUE(dut) << dut.error().ToString();
  const MassProperties expected = ScaleByDensity(BoxVolumeProperties({0.2, 0.1, 0.1}), 500.0);
  const MassProperties& mp = dut->bodies[0].mass_properties;
  EXPECT_NEAR(mp.mass, expected.mass, 1e-12);
  EXPECT_LE((mp.I_Bcm - expected.I_Bcm).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LE(mp.p_BoBcm.norm(), 1e-15);
}

// A nearly unit quaternion is normalised, to a fixed point of normalisation.
TEST(ValidateSceneTest, NormalisesNearlyUnitQuaternion) {
  Scene scene = TwoBoxes();
  scene.bodies[0].X_WB.q = Eigen::Quaterniond(1.0 + 5e-7, 0, 0, 0);
  Result<Scene> dut = ValidateScene(scene);
  ASSERT_TRUE(dut);
  const Eigen::Quaterniond q = dut->bodies[0].X_WB.q;
  EXPECT_EQ(q.normalized().coeffs(), q.coeffs());
  scene.bodies[0].X_WB.q = Eigen::Quaterniond(1.0 + 2e-6, 0, 0, 0);
  EXPECT_EQ(Pointers(ValidateScene(scene)), std::vector<std::string>{"/bodies/0/pose/orientation"});
}

// Every violation is reported, not only the first.
TEST(ValidateSceneTest, CollectsEveryViolation) {
  Scene scene = TwoBoxes();
  scene.bodies[0].shape = BoxShape{{0.1, -1, std::nan("")}};
  scene.bodies[1].id = 1;
  scene.bodies[1].friction = -1;
  scene.gravity = {0, 0, 2000};
  scene.ground.height = std::numeric_limits<double>::infinity();
  scene.demonstrations = {{1, 7}, {}};
  Result<Scene> dut = ValidateScene(scene);
  const std::vector<std::string> expected = {
      "/gravity",     "/ground/height",     "/bodies/0/shape/size/1", "/bodies/0/shape/size/2",
      "/bodies/1/id", "/bodies/1/friction", "/demonstrations/0/1",    "/demonstrations/1"};
  EXPECT_EQ(Pointers(dut), expected);
}

// Explicit inertia must be symmetric positive definite and obey the triangle inequality.
TEST(ValidateSceneTest, ChecksExplicitInertia) {
  Scene scene = TwoBoxes();
  scene.bodies[0].mass = 1.0;
  // Moments in 0.01 kg m^2: a 1 kg box of 0.1 x 0.2 x 0.3 m has at most m r^2 = 0.035.
  Eigen::Matrix3d I = 0.01 * Eigen::Vector3d(1, 1, 2).asDiagonal().toDenseMatrix();  // fine
  scene.bodies[0].inertia = I;
  EXPECT_TRUE(ValidateScene(scene));
  I(2, 2) = 0.021;
  scene.bodies[0].inertia = I;
  EXPECT_EQ(Pointers(ValidateScene(scene)), std::vector<std::string>{"/bodies/0/inertia"});
  I = 0.01 * Eigen::Vector3d(1, 1, 1).asDiagonal().toDenseMatrix();
  I(0, 1) = I(1, 0) = 0.015;  // eigenvalues -0.005, 0.01, 0.025
  scene.bodies[0].inertia = I;
  EXPECT_EQ(Pointers(ValidateScene(scene)), std::vector<std::string>{"/bodies/0/inertia"});
  I(0, 1) = 0.002;  // asymmetric
  scene.bodies[0].inertia = I;
  EXPECT_EQ(Pointers(ValidateScene(scene)), std::vector<std::string>{"/bodies/0/inertia"});
  I = 0.01 * Eigen::Vector3d(1, 0, 1).asDiagonal().toDenseMatrix();
  scene.bodies[0].inertia = I;
  EXPECT_EQ(Pointers(ValidateScene(scene)), std::vector<std::string>{"/bodies/0/inertia/1"});
}

// No mass inside a shape has a moment above m r^2 (r: the farthest the shape reaches from the
// centre of mass). 1e308 on a 1 kg box was accepted and gave a garbage verdict.
TEST(ValidateSceneTest, ExplicitInertiaIsBoundedByTheShape) {
  Scene scene = TwoBoxes();
  scene.bodies[0].mass = 1.0;
  scene.bodies[0].inertia = 1e308 * Eigen::Vector3d(1, 1, 1).asDiagonal().toDenseMatrix();
  Result<Scene> dut = ValidateScene(scene);
  ASSERT_EQ(Pointers(dut), std::vector<std::string>{"/bodies/0/inertia"});
  EXPECT_NE(dut.error().violations[0].detail.find("m r^2"), std::string::npos);
  // A point mass at the farthest corner is the bound: r^2 = 0.05^2 + 0.1^2 + 0.15^2 = 0.035.
  scene.bodies[0].inertia = 0.0349 * Eigen::Vector3d(1, 1, 1).asDiagonal().toDenseMatrix();
  EXPECT_TRUE(ValidateScene(scene));
  scene.bodies[0].inertia = 0.0351 * Eigen::Vector3d(1, 1, 1).asDiagonal().toDenseMatrix();
  EXPECT_FALSE(ValidateScene(scene));
}

// The mass ratio is checked among moving bodies only.
TEST(ValidateSceneTest, MassRatioIgnoresFixedBodies) {
  Scene scene = TwoBoxes();
  scene.bodies[0].mass = 1e-5;
  scene.bodies[1].mass = 1e2;
  EXPECT_EQ(Pointers(ValidateScene(scene)), std::vector<std::string>{"/bodies/0"});
  scene.bodies[1].fixed = true;
  EXPECT_TRUE(ValidateScene(scene));
}

// Limits on bodies, triangles and demonstrations apply.
TEST(ValidateSceneTest, AppliesLimits) {
  SceneLimits limits;
  limits.max_bodies = 1;
  EXPECT_EQ(Pointers(ValidateScene(TwoBoxes(), limits)), std::vector<std::string>{"/bodies"});
  limits = SceneLimits{};
  limits.max_triangles_per_scene = 20;
  Scene scene = TwoBoxes();
  scene.bodies[0].shape = MeshShape{"m", "", 1.0, CubeMesh(0.1)};
  scene.bodies[1].shape = MeshShape{"m", "", 1.0, CubeMesh(0.1)};
  EXPECT_EQ(Pointers(ValidateScene(scene, limits)), std::vector<std::string>{"/bodies"});
  limits.max_triangles_per_mesh = 10;
  EXPECT_EQ(Pointers(ValidateScene(scene, limits)),
            (std::vector<std::string>{"/bodies/0/shape/mesh", "/bodies/1/shape/mesh"}));
  EXPECT_EQ(Pointers(ValidateScene(Scene{})), std::vector<std::string>{"/bodies"});
}

// A fixed body cannot appear in a demonstration; a repeated one is reported where it repeats.
TEST(ValidateSceneTest, ChecksDemonstrations) {
  Scene scene = TwoBoxes();
  scene.bodies[0].fixed = true;
  scene.demonstrations = {{2, 1}, {2, 2}};
  EXPECT_EQ(Pointers(ValidateScene(scene)),
            (std::vector<std::string>{"/demonstrations/0/1", "/demonstrations/1/1"}));
}

}  // namespace
}  // namespace dismantle
