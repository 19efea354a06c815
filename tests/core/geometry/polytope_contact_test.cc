// Contact manifolds: exact contact polygons for resting faces, none for separated shapes.
#include "core/geometry/polytope_contact.h"

#include <gtest/gtest.h>

namespace dismantle {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

struct Posed {
  ConvexPolytope local;
  std::vector<PolytopeEdge> edges;
  WorldPolytope world;
  Posed(ConvexPolytope poly, const Matrix3d& R, const Vector3d& p) : local(std::move(poly)) {
    edges = EdgeAdjacency(local);
    PoseWorldPolytope(local, edges, R, p, &world);
  }
};

// A box sunk 1 mm into a larger box below touches at its four bottom corners.
TEST(PolytopeContactTest, FaceOnFaceGivesFourCorners) {
  Posed lower(MakeBoxPolytope(Vector3d(0.2, 0.2, 0.1)), Matrix3d::Identity(), Vector3d(0, 0, 0.05));
  Posed upper(MakeBoxPolytope(Vector3d(0.1, 0.1, 0.1)), Matrix3d::Identity(),
              Vector3d(0, 0, 0.149));
  std::vector<ContactPoint> dut;
  CollidePolytopes(lower.world, upper.world, 0.0, 0.1, 1e-4, &dut);
  ASSERT_EQ(dut.size(), 4u);
  for (const ContactPoint& c : dut) {
    EXPECT_NEAR(c.depth, 0.001, 1e-12);
    EXPECT_NEAR(c.normal.z(), 1.0, 1e-12);
    EXPECT_NEAR(std::abs(c.point.x()), 0.05, 1e-12);
    EXPECT_NEAR(c.weight, 1.0, 1e-9);  // 10 cm of boundary next to each corner
  }
}

// An overhanging box's manifold is clipped to the overlap rectangle.
TEST(PolytopeContactTest, OverhangIsClippedToOverlap) {
  Posed lower(MakeBoxPolytope(Vector3d(0.1, 0.1, 0.1)), Matrix3d::Identity(), Vector3d(0, 0, 0.05));
  Posed upper(MakeBoxPolytope(Vector3d(0.1, 0.1, 0.1)), Matrix3d::Identity(),
              Vector3d(0.07, 0, 0.1499));
  std::vector<ContactPoint> dut;
  CollidePolytopes(lower.world, upper.world, 0.0, 0.1, 1e-4, &dut);
  ASSERT_EQ(dut.size(), 4u);
  double min_x = 1, max_x = -1;
  for (const ContactPoint& c : dut) {
    min_x = std::min(min_x, c.point.x());
    max_x = std::max(max_x, c.point.x());
  }
  EXPECT_NEAR(min_x, 0.02, 1e-9);
  EXPECT_NEAR(max_x, 0.05, 1e-9);
}

// Separated boxes, and boxes separated only along an edge-edge axis, have no contact.
TEST(PolytopeContactTest, SeparatedShapesHaveNoContact) {
  Posed a(MakeBoxPolytope(Vector3d(0.1, 0.1, 0.1)), Matrix3d::Identity(), Vector3d::Zero());
  Posed b(MakeBoxPolytope(Vector3d(0.1, 0.1, 0.1)), Matrix3d::Identity(), Vector3d(0.1001, 0, 0));
  std::vector<ContactPoint> dut;
  CollidePolytopes(a.world, b.world, 0.0, 0.1, 1e-4, &dut);
  EXPECT_TRUE(dut.empty());
  // Rotated 45 degrees about two axes: face axes overlap, an edge axis separates.
  const Matrix3d R = (Eigen::AngleAxisd(M_PI / 4, Vector3d::UnitZ()) *
                      Eigen::AngleAxisd(M_PI / 4, Vector3d::UnitX()))
                         .toRotationMatrix();
  Posed c(MakeBoxPolytope(Vector3d(0.1, 0.1, 0.1)), R, Vector3d(0.1, 0.1, 0.0));
  CollidePolytopes(a.world, c.world, 0.0, 0.1, 1e-4, &dut);
  EXPECT_TRUE(dut.empty());
}

// A sphere resting on a box, and on the ground, gets one point along the normal.
TEST(PolytopeContactTest, SphereContacts) {
  Posed box(MakeBoxPolytope(Vector3d(0.2, 0.2, 0.1)), Matrix3d::Identity(), Vector3d(0, 0, 0.05));
  std::vector<ContactPoint> dut;
  CollidePolytopeSphere(box.world, Vector3d(0.01, 0, 0.1495), 0.05, 0.0, &dut);
  ASSERT_EQ(dut.size(), 1u);
  EXPECT_NEAR(dut[0].depth, 0.0005, 1e-12);
  EXPECT_NEAR(dut[0].normal.z(), 1.0, 1e-12);
  dut.clear();
  CollideGroundSphere(0.0, Vector3d(0, 0, 0.049), 0.05, 0.0, &dut);
  ASSERT_EQ(dut.size(), 1u);
  EXPECT_NEAR(dut[0].depth, 0.001, 1e-12);
}

// Every vertex of a box below the ground is a contact point.
TEST(PolytopeContactTest, GroundContactUsesVerticesBelow) {
  Posed box(MakeBoxPolytope(Vector3d(0.1, 0.1, 0.1)), Matrix3d::Identity(), Vector3d(0, 0, 0.0499));
  std::vector<ContactPoint> dut;
  CollideGroundPolytope(0.0, box.world, 0.0, &dut);
  EXPECT_EQ(dut.size(), 4u);
}

// A penetration tolerance ignores overlaps up to its depth.
TEST(PolytopeContactTest, ToleranceIgnoresShallowOverlap) {
  Posed lower(MakeBoxPolytope(Vector3d(0.1, 0.1, 0.1)), Matrix3d::Identity(), Vector3d(0, 0, 0.05));
  Posed upper(MakeBoxPolytope(Vector3d(0.1, 0.1, 0.1)), Matrix3d::Identity(),
              Vector3d(0, 0, 0.14999));
  std::vector<ContactPoint> dut;
  CollidePolytopes(lower.world, upper.world, 1e-4, 0.1, 1e-4, &dut);
  EXPECT_TRUE(dut.empty());
}

}  // namespace
}  // namespace dismantle
