// Tests of QuickHullVolume against qhull (ConvexHull): random, grid (many coplanar points) and
// CAD point sets agree; degenerate sets are refused, not guessed.

#include "core/geometry/hull_volume.h"

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "core/geometry/convex_polytope.h"
#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

double QhullVolume(const std::vector<Eigen::Vector3d>& points) {
  auto hull = ConvexHull(points);
  EXPECT_TRUE(hull.has_value());
  return hull ? PolytopeVolume(*hull) : -1.0;
}

// A fixed linear congruential sequence in [0, 1): deterministic points.
class Sequence {
 public:
  double Next() {
    state_ = state_ * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state_ >> 11) / 9007199254740992.0;
  }

 private:
  uint64_t state_ = 12345;
};

// Points on and inside a sphere: the hull volume matches qhull's.
TEST(HullVolumeTest, RandomBallMatchesQhull) {
  Sequence random;
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 2000; ++i) {
    Eigen::Vector3d p(2 * random.Next() - 1, 2 * random.Next() - 1, 2 * random.Next() - 1);
    if (i % 2 == 0) p.normalize();
    points.push_back(p);
  }
  const auto dut = QuickHullVolume(points, 1e-9);
  ASSERT_TRUE(dut.has_value());
  EXPECT_NEAR(*dut, QhullVolume(points), 1e-9);
}

// A 6 x 6 x 6 grid: every boundary point is coplanar with a face, none but 8 are corners.
TEST(HullVolumeTest, GridIsTheCube) {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j)
      for (int k = 0; k < 6; ++k)
        points.emplace_back(0.2 * i, 0.2 * j, 0.2 * k);
  const auto dut = QuickHullVolume(points, 1e-9);
  ASSERT_TRUE(dut.has_value());
  EXPECT_NEAR(*dut, 1.0, 1e-12);
}

// The vertices of the ASAP parts cut by a few planes: the cost the decomposition weighs.
TEST(HullVolumeTest, CadHalvesMatchQhull) {
  const std::string dir = std::string(DISMANTLE_SHARED_DATA_DIR) + "/asap_beam_assembly";
  for (const char* part : {"0", "2", "6"}) {
    const TriangleMesh mesh = **testing::LoadMeshFile(dir + "/" + part + ".obj");
    for (int k = 0; k < 6; ++k) {
      const Eigen::Vector3d n =
          Eigen::Vector3d(std::cos(k), std::sin(1.3 * k), 0.3 * k - 0.7).normalized();
      double mean = 0.0;
      for (const Eigen::Vector3d& v : mesh.vertices)
        mean += n.dot(v);
      mean /= static_cast<double>(mesh.vertices.size());
      std::vector<Eigen::Vector3d> half;
      for (const Eigen::Vector3d& v : mesh.vertices)
        if (n.dot(v) <= mean) half.push_back(v);
      const double expected = QhullVolume(half);
      const auto dut = QuickHullVolume(half, 1e-7);
      ASSERT_TRUE(dut.has_value()) << "part " << part << " cut " << k;
      EXPECT_NEAR(*dut, expected, 1e-5 * expected) << "part " << part << " cut " << k;
    }
  }
}

// Too few, coincident, collinear or coplanar points have no volume to report.
TEST(HullVolumeTest, DegenerateIsRefused) {
  const std::vector<Eigen::Vector3d> three = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_FALSE(QuickHullVolume(three, 1e-9).has_value());
  std::vector<Eigen::Vector3d> flat;
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j)
      flat.emplace_back(i, j, 1e-12 * i * j);
  EXPECT_FALSE(QuickHullVolume(flat, 1e-9).has_value());
  const std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {3, 3, 3}};
  EXPECT_FALSE(QuickHullVolume(line, 1e-9).has_value());
  const std::vector<Eigen::Vector3d> same(5, Eigen::Vector3d(1, 2, 3));
  EXPECT_FALSE(QuickHullVolume(same, 1e-9).has_value());
  const std::vector<Eigen::Vector3d> nan = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, NAN}};
  EXPECT_FALSE(QuickHullVolume(nan, 1e-9).has_value());
}

}  // namespace
}  // namespace dismantle
