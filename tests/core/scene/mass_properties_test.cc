#include "core/scene/mass_properties.h"

#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace dismantle {
namespace {

constexpr double kPi = 3.14159265358979323846;

// The box [-sx/2, sx/2] x ... as 12 outward triangles.
TriangleMesh BoxMesh(const Eigen::Vector3d& size) {
  TriangleMesh mesh;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d unit(i & 1, (i >> 1) & 1, (i >> 2) & 1);
    mesh.vertices.push_back((unit - Eigen::Vector3d::Constant(0.5)).cwiseProduct(size));
  }
  mesh.triangles = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                    {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  return mesh;
}

void ExpectNear(const MassProperties& a, const MassProperties& b, double tol) {
  EXPECT_NEAR(a.mass, b.mass, tol);
  EXPECT_LE((a.p_BoBcm - b.p_BoBcm).cwiseAbs().maxCoeff(), tol)
      << a.p_BoBcm.transpose() << " vs " << b.p_BoBcm.transpose();
  EXPECT_LE((a.I_Bcm - b.I_Bcm).cwiseAbs().maxCoeff(), tol) << a.I_Bcm << "\nvs\n" << b.I_Bcm;
}

// Box formulas: V = abc, Ixx = V (b^2 + c^2) / 12.
TEST(MassPropertiesTest, Box) {
  const MassProperties dut = BoxVolumeProperties({1, 2, 3});
  EXPECT_DOUBLE_EQ(dut.mass, 6.0);
  EXPECT_DOUBLE_EQ(dut.I_Bcm(0, 0), 6.0 * 13 / 12);
  EXPECT_DOUBLE_EQ(dut.I_Bcm(1, 1), 6.0 * 10 / 12);
  EXPECT_DOUBLE_EQ(dut.I_Bcm(2, 2), 6.0 * 5 / 12);
  EXPECT_EQ(dut.I_Bcm(0, 1), 0.0);
}

// A box and the same box as a 12-triangle mesh agree to 1e-9.
TEST(MassPropertiesTest, BoxMeshMatchesBox) {
  const Eigen::Vector3d size(0.3, 1.7, 2.2);
  Result<MassProperties> dut = MeshVolumeProperties(BoxMesh(size));
  ASSERT_TRUE(dut) << dut.error().ToString();
  ExpectNear(*dut, BoxVolumeProperties(size), 1e-9);
  const MassProperties steel = ScaleByDensity(*dut, 7850.0);
  ExpectNear(steel, ScaleByDensity(BoxVolumeProperties(size), 7850.0), 1e-9);
}

// A translated and rotated mesh gives the transformed box properties.
TEST(MassPropertiesTest, MovedMeshMatchesTransform) {
  const Eigen::Vector3d size(0.5, 1.0, 2.0);
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Vector3d p(12.0, -30.0, 7.5);
  TriangleMesh mesh = BoxMesh(size);
  for (auto& v : mesh.vertices)
    v = R * v + p;
  Result<MassProperties> dut = MeshVolumeProperties(mesh);
  ASSERT_TRUE(dut);
  const MassProperties expected = Transform(BoxVolumeProperties(size), R, p);
  ExpectNear(*dut, expected, 1e-9);
  EXPECT_GT(std::abs(dut->I_Bcm(0, 1)), 1e-3);  // really rotated
}

// Sphere: V = 4/3 pi r^3, I = 2/5 V r^2.
TEST(MassPropertiesTest, Sphere) {
  const MassProperties dut = SphereVolumeProperties(0.5);
  EXPECT_NEAR(dut.mass, 4.0 / 3.0 * kPi * 0.125, 1e-15);
  EXPECT_NEAR(dut.I_Bcm(1, 1), 0.4 * dut.mass * 0.25, 1e-15);
  EXPECT_EQ(dut.I_Bcm(0, 1), 0.0);
}

// Cylinder about z: Izz = V r^2 / 2, Ixx = V (3 r^2 + L^2) / 12.
TEST(MassPropertiesTest, Cylinder) {
  const MassProperties dut = CylinderVolumeProperties(0.2, 1.5);
  const double v = kPi * 0.04 * 1.5;
  EXPECT_NEAR(dut.mass, v, 1e-15);
  EXPECT_NEAR(dut.I_Bcm(2, 2), v * 0.04 / 2, 1e-15);
  EXPECT_NEAR(dut.I_Bcm(0, 0), v * (3 * 0.04 + 2.25) / 12, 1e-15);
  EXPECT_NEAR(dut.I_Bcm(1, 1), dut.I_Bcm(0, 0), 1e-15);
}

// A fine polygonal cylinder mesh converges to the analytic cylinder.
TEST(MassPropertiesTest, CylinderMeshConverges) {
  const int n = 2000;
  const double r = 0.3, len = 0.8;
  TriangleMesh mesh;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * kPi * i / n;
    mesh.vertices.emplace_back(r * std::cos(a), r * std::sin(a), -len / 2);
    mesh.vertices.emplace_back(r * std::cos(a), r * std::sin(a), len / 2);
  }
  const int bottom = static_cast<int>(mesh.vertices.size());
  mesh.vertices.emplace_back(0, 0, -len / 2);
  mesh.vertices.emplace_back(0, 0, len / 2);
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    const int b0 = 2 * i, t0 = 2 * i + 1, b1 = 2 * j, t1 = 2 * j + 1;
    mesh.triangles.push_back({b0, b1, t1});
    mesh.triangles.push_back({b0, t1, t0});
    mesh.triangles.push_back({bottom, b1, b0});
    mesh.triangles.push_back({bottom + 1, t0, t1});
  }
  Result<MassProperties> dut = MeshVolumeProperties(mesh);
  ASSERT_TRUE(dut);
  const MassProperties expected = CylinderVolumeProperties(r, len);
  EXPECT_NEAR(dut->mass / expected.mass, 1.0, 1e-5);
  EXPECT_NEAR(dut->I_Bcm(0, 0) / expected.I_Bcm(0, 0), 1.0, 1e-5);
  EXPECT_NEAR(dut->I_Bcm(2, 2) / expected.I_Bcm(2, 2), 1.0, 1e-5);
}

// The unit right tetrahedron: V = 1/6, COM = 1/4, Ixx_cm = 1/80, Ixy_cm = 1/480 (times the
// density; the product of inertia is -integral(xy) shifted to the COM).
TEST(MassPropertiesTest, Tetrahedron) {
  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  Result<MassProperties> dut = MeshVolumeProperties(mesh);
  ASSERT_TRUE(dut) << dut.error().ToString();
  EXPECT_NEAR(dut->mass, 1.0 / 6, 1e-15);
  EXPECT_LE((dut->p_BoBcm - Eigen::Vector3d::Constant(0.25)).norm(), 1e-15);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(dut->I_Bcm(k, k), 1.0 / 80, 1e-15);
  EXPECT_NEAR(dut->I_Bcm(0, 1), 1.0 / 480, 1e-15);
  EXPECT_NEAR(dut->I_Bcm(1, 2), 1.0 / 480, 1e-15);
  EXPECT_NEAR(dut->I_Bcm(1, 0), dut->I_Bcm(0, 1), 1e-18);
}

// An inside-out or empty mesh has no volume properties.
TEST(MassPropertiesTest, RejectsInwardAndEmptyMeshes) {
  TriangleMesh mesh = BoxMesh({1, 1, 1});
  for (auto& t : mesh.triangles)
    std::swap(t[1], t[2]);
  EXPECT_FALSE(MeshVolumeProperties(mesh));
  EXPECT_FALSE(MeshVolumeProperties(TriangleMesh{}));
}

// Two unit cubes side by side combine into a 2 x 1 x 1 box.
TEST(MassPropertiesTest, CombineTwoCubesIsOneBox) {
  const MassProperties cube = BoxVolumeProperties({1, 1, 1});
  const Eigen::Matrix3d I3 = Eigen::Matrix3d::Identity();
  const MassProperties dut =
      Combine(Transform(cube, I3, {-0.5, 0, 0}), Transform(cube, I3, {0.5, 0, 0}));
  ExpectNear(dut, BoxVolumeProperties({2, 1, 1}), 1e-14);
  // Combining with nothing changes nothing.
  ExpectNear(Combine(MassProperties{}, cube), cube, 0.0);
}

// Transform rotates the inertia and moves the centre of mass.
TEST(MassPropertiesTest, TransformRotatesInertia) {
  const MassProperties box = BoxVolumeProperties({1, 2, 3});
  const Eigen::Matrix3d Rz =
      Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const MassProperties dut = Transform(box, Rz, {1, 2, 3});
  EXPECT_NEAR(dut.I_Bcm(0, 0), box.I_Bcm(1, 1), 1e-14);
  EXPECT_NEAR(dut.I_Bcm(1, 1), box.I_Bcm(0, 0), 1e-14);
  EXPECT_EQ(dut.p_BoBcm, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(dut.mass, box.mass);
}

}  // namespace
}  // namespace dismantle
