// Tests of ConvexHull: merged coplanar faces, orientation, degenerate input, determinism.

#include <cmath>
#include <set>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "core/geometry/convex_polytope.h"

namespace dismantle {
namespace {

std::vector<Eigen::Vector3d> BoxCorners(const Eigen::Vector3d& size) {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 8; ++i) {
    points.emplace_back((i & 1) ? size.x() : 0.0, (i & 2) ? size.y() : 0.0,
                        (i & 4) ? size.z() : 0.0);
  }
  return points;
}

// Every face is planar, convex and counter-clockwise seen from outside; every vertex is inside
// every face's half-space.
void ExpectWellFormed(const ConvexPolytope& dut) {
  for (const ConvexPolytope::Face& face : dut.faces) {
    ASSERT_GE(face.loop.size(), 3u);
    EXPECT_NEAR(face.normal.norm(), 1.0, 1e-12);
    for (size_t i = 0; i < face.loop.size(); ++i) {
      const Eigen::Vector3d& a = dut.vertices[face.loop[i]];
      const Eigen::Vector3d& b = dut.vertices[face.loop[(i + 1) % face.loop.size()]];
      const Eigen::Vector3d& c = dut.vertices[face.loop[(i + 2) % face.loop.size()]];
      EXPECT_NEAR(face.normal.dot(a), face.offset, 1e-9);
      EXPECT_GT((b - a).cross(c - b).dot(face.normal), 0.0) << "loop not CCW from outside";
    }
    for (const Eigen::Vector3d& v : dut.vertices) {
      EXPECT_LE(face.normal.dot(v), face.offset + 1e-9);
    }
  }
  // Euler's formula for a convex polytope.
  EXPECT_EQ(dut.vertices.size() - dut.edges.size() + dut.faces.size(), 2u);
}

// A box's hull has 6 quad faces, 8 vertices and 12 edges, even with redundant points on its
// faces, edges and inside.
TEST(ConvexHullTest, BoxHasSixQuadFaces) {
  std::vector<Eigen::Vector3d> points = BoxCorners(Eigen::Vector3d(2, 3, 4));
  points.emplace_back(1, 1.5, 2);  // inside
  points.emplace_back(1, 0, 0);    // on an edge
  points.emplace_back(1, 1.5, 0);  // on a face
  points.emplace_back(2, 3, 4);    // duplicate corner
  auto dut = ConvexHull(points);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  EXPECT_EQ(dut->vertices.size(), 8u);
  EXPECT_EQ(dut->faces.size(), 6u);
  EXPECT_EQ(dut->edges.size(), 12u);
  for (const auto& face : dut->faces)
    EXPECT_EQ(face.loop.size(), 4u);
  ExpectWellFormed(*dut);
  EXPECT_NEAR(PolytopeVolume(*dut), 24.0, 1e-12);
}

// A rotated box with single-precision noise on its coordinates still gives 6 merged faces.
TEST(ConvexHullTest, NoisyRotatedBoxMergesFaces) {
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  std::vector<Eigen::Vector3d> points;
  for (const Eigen::Vector3d& p : BoxCorners(Eigen::Vector3d(7.62, 1.27, 1.5))) {
    const Eigen::Vector3d q = r * p;
    points.emplace_back(static_cast<float>(q.x()), static_cast<float>(q.y()),
                        static_cast<float>(q.z()));
  }
  auto dut = ConvexHull(points);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  EXPECT_EQ(dut->vertices.size(), 8u);
  EXPECT_EQ(dut->faces.size(), 6u);
}

// A fine cylinder hull keeps only its rim vertices, with two n-gon caps.
TEST(ConvexHullTest, PrismCaps) {
  std::vector<Eigen::Vector3d> points;
  const int n = 24;
  for (int k = 0; k < n; ++k) {
    const double a = 2 * M_PI * k / n;
    points.emplace_back(std::cos(a), std::sin(a), -1);
    points.emplace_back(std::cos(a), std::sin(a), 1);
    points.emplace_back(0.5 * std::cos(a), 0.5 * std::sin(a), 0);  // inside
  }
  auto dut = ConvexHull(points);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  EXPECT_EQ(dut->vertices.size(), 2u * n);
  EXPECT_EQ(dut->faces.size(), static_cast<size_t>(n + 2));
  ExpectWellFormed(*dut);
}

// Too few, coplanar, or non-finite points are invalid arguments.
TEST(ConvexHullTest, DegenerateInput) {
  std::vector<Eigen::Vector3d> three = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  auto few = ConvexHull(three);
  ASSERT_FALSE(few.has_value());
  EXPECT_EQ(few.error().code, ErrorCode::kInvalidArgument);
  std::vector<Eigen::Vector3d> flat = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {2, 3, 0}};
  auto coplanar = ConvexHull(flat);
  ASSERT_FALSE(coplanar.has_value());
  EXPECT_EQ(coplanar.error().code, ErrorCode::kInvalidArgument);
  std::vector<Eigen::Vector3d> nan = BoxCorners(Eigen::Vector3d(1, 1, 1));
  nan[3].x() = std::nan("");
  EXPECT_FALSE(ConvexHull(nan).has_value());
}

// The same input gives the same polytope, vertex for vertex.
TEST(ConvexHullTest, Deterministic) {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 200; ++i) {
    points.emplace_back(std::sin(i * 1.7), std::cos(i * 2.3), std::sin(i * 0.37 + 1));
  }
  auto a = ConvexHull(points);
  auto b = ConvexHull(points);
  ASSERT_TRUE(a && b);
  ASSERT_EQ(a->vertices.size(), b->vertices.size());
  for (size_t i = 0; i < a->vertices.size(); ++i)
    EXPECT_EQ(a->vertices[i], b->vertices[i]);
  ASSERT_EQ(a->faces.size(), b->faces.size());
  for (size_t i = 0; i < a->faces.size(); ++i)
    EXPECT_EQ(a->faces[i].loop, b->faces[i].loop);
  ExpectWellFormed(*a);
}

}  // namespace
}  // namespace dismantle
