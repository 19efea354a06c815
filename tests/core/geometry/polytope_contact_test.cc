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

// Two Jenga blocks crossed, the upper one's end flush with the lower one's side and tilted so the
// depth varies across the contact. A turn of 1e-7 rad about z puts one end corner outside the
// side plane: the clip adds a vertex in the middle of the flush edge. The loads must not notice
// (force and moment within rounding of the untouched manifold's); lumped as weight x depth the
// tilt moment jumped by about 10 %, and an 18-level tower with block 19 pulled stalled on it.
TEST(PolytopeContactTest, VertexOnAFlushEdgeMovesNoLoad) {
  Posed lower(MakeBoxPolytope(Vector3d(0.025, 0.075, 0.015)), Matrix3d::Identity(),
              Vector3d(0.025, 0, 0.0075));
  struct Sum {
    size_t points = 0;
    double force = 0.0;
    Vector3d moment = Vector3d::Zero();
  };
  auto loads = [&](double turn) {
    const Matrix3d R =
        (Eigen::AngleAxisd(turn, Vector3d::UnitZ()) * Eigen::AngleAxisd(1.3e-4, Vector3d::UnitX()))
            .toRotationMatrix();
    Posed upper(MakeBoxPolytope(Vector3d(0.075, 0.025, 0.015)), R,
                Vector3d(0, 0, 0.015 + 0.0075 - 5e-6));
    std::vector<ContactPoint> dut;
    CollidePolytopes(lower.world, upper.world, 0.0, 0.075, 7.5e-5, &dut);
    Sum sum;
    sum.points = dut.size();
    const Vector3d centre(0.025, 0, 0.015);
    for (const ContactPoint& c : dut) {
      EXPECT_GE(c.load, 0.0);
      sum.force += c.load;
      sum.moment += c.load * (c.point - centre).cross(c.normal);
    }
    return sum;
  };
  const Sum flush = loads(0.0), cut = loads(1e-7);
  EXPECT_EQ(flush.points, 4u);
  EXPECT_EQ(cut.points, 5u);  // the case this test is about
  EXPECT_NEAR(cut.force, flush.force, 1e-6 * flush.force);
  EXPECT_GT(flush.moment.norm(), 0.0);
  EXPECT_NEAR((cut.moment - flush.moment).norm(), 0.0, 1e-4 * flush.moment.norm());
  // The loads integrate the linear pressure: the total is the mean depth over the boundary
  // times the perimeter over the reference length (a 25 x 25 mm square here).
  double mean_depth = 0.0;
  {
    std::vector<ContactPoint> dut;
    Posed upper(MakeBoxPolytope(Vector3d(0.075, 0.025, 0.015)),
                Eigen::AngleAxisd(1.3e-4, Vector3d::UnitX()).toRotationMatrix(),
                Vector3d(0, 0, 0.015 + 0.0075 - 5e-6));
    CollidePolytopes(lower.world, upper.world, 0.0, 0.075, 7.5e-5, &dut);
    for (const ContactPoint& c : dut)
      mean_depth += c.depth / static_cast<double>(dut.size());
  }
  EXPECT_NEAR(flush.force, mean_depth * 0.1 / 0.075, 1e-9 * flush.force);
}

}  // namespace
}  // namespace dismantle
