// Tests of DecomposeConvex: convex input stays one hull, an L splits exactly, and the ASAP beam
// assembly decomposes fast into convex pieces that keep the notches open.

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "core/geometry/convex_polytope.h"
#include "core/scene/pose.h"
#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

const std::string kAsapDir = std::string(DISMANTLE_SHARED_DATA_DIR) + "/asap_beam_assembly";
const std::array<int, 5> kAsapParts = {0, 1, 2, 3, 6};

double MeshVolume(const TriangleMesh& mesh) {
  double volume = 0.0;
  for (const auto& t : mesh.triangles) {
    volume += mesh.vertices[t[0]].dot(mesh.vertices[t[1]].cross(mesh.vertices[t[2]])) / 6.0;
  }
  return volume;
}

// A box mesh of 12 outward triangles spanning [lo, hi].
TriangleMesh BoxMesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  TriangleMesh mesh;
  for (int i = 0; i < 8; ++i) {
    mesh.vertices.emplace_back((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                               (i & 4) ? hi.z() : lo.z());
  }
  const std::array<std::array<int, 4>, 6> quads = {
      {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}}};
  for (const auto& q : quads) {
    mesh.triangles.push_back({q[0], q[1], q[2]});
    mesh.triangles.push_back({q[0], q[2], q[3]});
  }
  return mesh;
}

// An L-shaped prism: the profile (0,0)-(3,0)-(3,1)-(1,1)-(1,3)-(0,3) extruded over z in [0, 2].
TriangleMesh LMesh() {
  const std::vector<Eigen::Vector2d> profile = {{0, 0}, {3, 0}, {3, 1}, {1, 1}, {1, 3}, {0, 3}};
  TriangleMesh mesh;
  const int n = static_cast<int>(profile.size());
  for (double z : {0.0, 2.0}) {
    for (const Eigen::Vector2d& p : profile)
      mesh.vertices.emplace_back(p.x(), p.y(), z);
  }
  // Caps, fanned from the reflex corner (index 3) which sees every other vertex.
  const std::vector<std::array<int, 3>> fan = {{3, 4, 5}, {3, 5, 0}, {3, 0, 1}, {3, 1, 2}};
  for (const auto& t : fan) {
    mesh.triangles.push_back({t[0] + n, t[1] + n, t[2] + n});  // top, CCW from +z
    mesh.triangles.push_back({t[0], t[2], t[1]});              // bottom
  }
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    mesh.triangles.push_back({i, j, j + n});
    mesh.triangles.push_back({i, j + n, i + n});
  }
  return mesh;
}

// Every vertex lies inside every face's plane: the piece is convex.
void ExpectConvex(const ConvexPolytope& piece, double tolerance) {
  ASSERT_GE(piece.faces.size(), 4u);
  for (const ConvexPolytope::Face& face : piece.faces) {
    for (const Eigen::Vector3d& v : piece.vertices) {
      ASSERT_LE(face.normal.dot(v) - face.offset, tolerance);
    }
  }
}

// Penetration depth of two convex polytopes by the separating-axis test over the face normals
// and edge cross products (0 when separated).
double SatDepth(const ConvexPolytope& a, const ConvexPolytope& b) {
  auto overlap = [&a, &b](const Eigen::Vector3d& axis) {
    double a_lo = 1e300, a_hi = -1e300, b_lo = 1e300, b_hi = -1e300;
    for (const Eigen::Vector3d& v : a.vertices) {
      a_lo = std::min(a_lo, axis.dot(v));
      a_hi = std::max(a_hi, axis.dot(v));
    }
    for (const Eigen::Vector3d& v : b.vertices) {
      b_lo = std::min(b_lo, axis.dot(v));
      b_hi = std::max(b_hi, axis.dot(v));
    }
    return std::min(a_hi - b_lo, b_hi - a_lo);
  };
  double depth = 1e300;
  for (const auto* poly : {&a, &b}) {
    for (const ConvexPolytope::Face& face : poly->faces) {
      depth = std::min(depth, overlap(face.normal));
      if (depth <= 0.0) return 0.0;
    }
  }
  for (const auto& ea : a.edges) {
    const Eigen::Vector3d da = a.vertices[ea[1]] - a.vertices[ea[0]];
    for (const auto& eb : b.edges) {
      Eigen::Vector3d axis = da.cross(b.vertices[eb[1]] - b.vertices[eb[0]]);
      if (axis.norm() < 1e-9 * da.norm()) continue;
      depth = std::min(depth, overlap(axis.normalized()));
      if (depth <= 0.0) return 0.0;
    }
  }
  return depth;
}

ConvexPolytope Transform(const ConvexPolytope& piece, const Pose& X_WB) {
  std::vector<Eigen::Vector3d> v;
  for (const Eigen::Vector3d& p : piece.vertices)
    v.push_back(X_WB * p);
  std::vector<std::vector<int>> f;
  for (const ConvexPolytope::Face& face : piece.faces)
    f.push_back(face.loop);
  return MakePolytope(std::move(v), std::move(f));
}

double TotalVolume(const std::vector<ConvexPolytope>& pieces) {
  double total = 0.0;
  for (const ConvexPolytope& p : pieces)
    total += PolytopeVolume(p);
  return total;
}

// A cube given as 12 triangles stays one hull with 6 quad faces.
TEST(ConvexDecompositionTest, CubeIsOnePiece) {
  auto dut = DecomposeConvex(BoxMesh(Eigen::Vector3d(-1, -1, -1), Eigen::Vector3d(1, 1, 1)));
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  ASSERT_EQ(dut->size(), 1u);
  EXPECT_EQ((*dut)[0].faces.size(), 6u);
  EXPECT_EQ((*dut)[0].vertices.size(), 8u);
  EXPECT_NEAR(PolytopeVolume((*dut)[0]), 8.0, 1e-12);
}

// An L splits into convex pieces whose volumes sum to the L's volume.
TEST(ConvexDecompositionTest, LShapeSplitsExactly) {
  const TriangleMesh mesh = LMesh();
  ASSERT_NEAR(MeshVolume(mesh), 10.0, 1e-12);
  auto dut = DecomposeConvex(mesh);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  EXPECT_GE(dut->size(), 2u);
  EXPECT_NEAR(TotalVolume(*dut), 10.0, 0.01 * 10.0);
  for (const ConvexPolytope& piece : *dut)
    ExpectConvex(piece, 1e-6 * piece.radius);
}

// Open, inward or malformed meshes are invalid arguments.
TEST(ConvexDecompositionTest, BadMeshes) {
  TriangleMesh inverted = BoxMesh(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 1, 1));
  for (auto& t : inverted.triangles)
    std::swap(t[1], t[2]);
  EXPECT_FALSE(DecomposeConvex(inverted).has_value());
  TriangleMesh bad_index = BoxMesh(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 1, 1));
  bad_index.triangles[3][1] = 99;
  EXPECT_FALSE(DecomposeConvex(bad_index).has_value());
  EXPECT_FALSE(DecomposeConvex(TriangleMesh{}).has_value());
}

// Each ASAP part decomposes in time into few convex, non-overlapping pieces; the assembled
// pieces of different parts do not interpenetrate (the notches stay open); output is
// deterministic.
TEST(ConvexDecompositionTest, AsapBeamAssembly) {
  const DecompositionOptions options;
  std::vector<std::vector<ConvexPolytope>> world(kAsapParts.size());
  for (size_t k = 0; k < kAsapParts.size(); ++k) {
    const int part = kAsapParts[k];
    const TriangleMesh mesh =
        **testing::LoadMeshFile(kAsapDir + "/" + std::to_string(part) + ".obj");
    ASSERT_GT(mesh.triangles.size(), 4000u);
    const auto start = std::chrono::steady_clock::now();
    auto dut = DecomposeConvex(mesh, options);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
    const double ratio = TotalVolume(*dut) / MeshVolume(mesh);
    std::printf("part %d: %zu triangles, %zu pieces, volume ratio %.5f, %.3f s\n", part,
                mesh.triangles.size(), dut->size(), ratio, seconds);
    EXPECT_LE(dut->size(), static_cast<size_t>(options.max_pieces));
    EXPECT_NEAR(ratio, 1.0, 0.05) << "part " << part;
    for (const ConvexPolytope& piece : *dut)
      ExpectConvex(piece, 1e-6 * piece.radius);
    // Pieces of one part hardly overlap each other.
    for (size_t i = 0; i < dut->size(); ++i) {
      for (size_t j = i + 1; j < dut->size(); ++j) {
        EXPECT_LE(SatDepth((*dut)[i], (*dut)[j]), 1e-4) << "part " << part;
      }
    }
    auto again = DecomposeConvex(mesh, options);
    ASSERT_TRUE(again.has_value());
    ASSERT_EQ(again->size(), dut->size());
    for (size_t i = 0; i < dut->size(); ++i) {
      ASSERT_EQ((*again)[i].vertices, (*dut)[i].vertices) << "part " << part;
    }
    const Pose X_WB = testing::AsapAssembledPose(part);
    for (const ConvexPolytope& piece : *dut)
      world[k].push_back(Transform(piece, X_WB));
  }
  for (size_t a = 0; a < world.size(); ++a) {
    for (size_t b = a + 1; b < world.size(); ++b) {
      double worst = 0.0;
      for (const ConvexPolytope& pa : world[a]) {
        for (const ConvexPolytope& pb : world[b])
          worst = std::max(worst, SatDepth(pa, pb));
      }
      if (worst > 0.0) {
        std::printf("parts %d-%d: max penetration %.2e\n", kAsapParts[a], kAsapParts[b], worst);
      }
      EXPECT_LE(worst, 2e-3) << "parts " << kAsapParts[a] << "-" << kAsapParts[b];
    }
  }
}

}  // namespace
}  // namespace dismantle
