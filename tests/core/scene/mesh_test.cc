#include "core/scene/mesh.h"

#include <cmath>
#include <cstring>
#include <string>

#include <gtest/gtest.h>

namespace dismantle {
namespace {

// The axis-aligned cube [0, 1]^3 as 12 outward-facing triangles; vertex i has coordinates
// (i & 1, i >> 1 & 1, i >> 2 & 1).
TriangleMesh UnitCube() {
  TriangleMesh mesh;
  for (int i = 0; i < 8; ++i)
    mesh.vertices.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  mesh.triangles = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                    {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  return mesh;
}

std::string CubeObj() {
  // Quads, v/vt/vn forms and a comment: everything a real exporter writes.
  return "# cube\n"
         "o cube\n"
         "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n"
         "vt 0 0\nvn 0 0 1\n"
         "s off\n"
         "f 1/1/1 3/1/1 4/1/1 2/1/1\n"
         "f 5//1 6//1 8//1 7//1\n"
         "f 1/1 2/1 6/1 5/1\n"
         "f 3 7 8 4\r\n"
         "f -8 -4 -2 -6\n"  // 1 5 7 3, written with negative indices
         "f 2 4 8 6\n";
}

std::string BinaryStl(const TriangleMesh& mesh, const std::string& header) {
  std::string out(80, ' ');
  std::memcpy(out.data(), header.data(), std::min<size_t>(header.size(), 80));
  const uint32_t n = static_cast<uint32_t>(mesh.triangles.size());
  out.append(reinterpret_cast<const char*>(&n), 4);
  for (const auto& t : mesh.triangles) {
    float rec[12] = {0, 0, 0};
    for (int c = 0; c < 3; ++c) {
      for (int k = 0; k < 3; ++k)
        rec[3 + 3 * c + k] = static_cast<float>(mesh.vertices[t[c]][k]);
    }
    out.append(reinterpret_cast<const char*>(rec), sizeof rec);
    out.append(2, '\0');
  }
  return out;
}

// A closed cube is watertight with volume 1.
TEST(AnalyzeMeshTest, CubeIsWatertight) {
  Result<MeshReport> dut = AnalyzeMesh(UnitCube());
  ASSERT_TRUE(dut) << dut.error().ToString();
  EXPECT_EQ(dut->triangles, 12);
  EXPECT_TRUE(dut->watertight);
  EXPECT_EQ(dut->boundary_edges, 0);
  EXPECT_EQ(dut->non_manifold_edges, 0);
  EXPECT_EQ(dut->inconsistent_edges, 0);
  EXPECT_EQ(dut->degenerate_triangles, 0);
  EXPECT_EQ(dut->first_degenerate, -1);
  EXPECT_NEAR(dut->signed_volume, 1.0, 1e-12);
}

// Removing a triangle opens three edges.
TEST(AnalyzeMeshTest, MissingTriangleLeavesBoundary) {
  TriangleMesh mesh = UnitCube();
  mesh.triangles.pop_back();
  Result<MeshReport> dut = AnalyzeMesh(mesh);
  ASSERT_TRUE(dut);
  EXPECT_EQ(dut->boundary_edges, 3);
  EXPECT_FALSE(dut->watertight);
}

// A flipped triangle traverses its three edges in the same direction as its neighbours.
TEST(AnalyzeMeshTest, FlippedTriangleIsInconsistent) {
  TriangleMesh mesh = UnitCube();
  std::swap(mesh.triangles[3][1], mesh.triangles[3][2]);
  Result<MeshReport> dut = AnalyzeMesh(mesh);
  ASSERT_TRUE(dut);
  EXPECT_EQ(dut->inconsistent_edges, 3);
  EXPECT_FALSE(dut->watertight);
}

// An inside-out cube is closed and consistent but has negative volume.
TEST(AnalyzeMeshTest, InwardCubeHasNegativeVolume) {
  TriangleMesh mesh = UnitCube();
  for (auto& t : mesh.triangles)
    std::swap(t[1], t[2]);
  Result<MeshReport> dut = AnalyzeMesh(mesh);
  ASSERT_TRUE(dut);
  EXPECT_TRUE(dut->watertight);
  EXPECT_NEAR(dut->signed_volume, -1.0, 1e-12);
}

// A triangle used twice makes its edges non-manifold.
TEST(AnalyzeMeshTest, DuplicateTriangleIsNonManifold) {
  TriangleMesh mesh = UnitCube();
  mesh.triangles.push_back(mesh.triangles[0]);
  Result<MeshReport> dut = AnalyzeMesh(mesh);
  ASSERT_TRUE(dut);
  EXPECT_EQ(dut->non_manifold_edges, 3);
  EXPECT_FALSE(dut->watertight);
}

// Collinear corners and repeated indices count as degenerate.
TEST(AnalyzeMeshTest, CountsDegenerateTriangles) {
  TriangleMesh mesh = UnitCube();
  mesh.vertices.emplace_back(0.5, 0, 0);
  mesh.triangles.push_back({0, 8, 1});
  mesh.triangles.push_back({2, 2, 3});
  Result<MeshReport> dut = AnalyzeMesh(mesh);
  ASSERT_TRUE(dut);
  EXPECT_EQ(dut->degenerate_triangles, 2);
  EXPECT_EQ(dut->first_degenerate, 12);
}

// Index errors name the triangle and corner under the given pointer.
TEST(AnalyzeMeshTest, RejectsOutOfRangeIndices) {
  TriangleMesh mesh = UnitCube();
  mesh.triangles[5][2] = 8;
  mesh.triangles[7][0] = -1;
  Result<MeshReport> dut = AnalyzeMesh(mesh, "/bodies/0/shape");
  ASSERT_FALSE(dut);
  EXPECT_EQ(dut.error().code, ErrorCode::kInvalidArgument);
  ASSERT_EQ(dut.error().violations.size(), 2u);
  EXPECT_EQ(dut.error().violations[0].pointer, "/bodies/0/shape/triangles/5/2");
  EXPECT_EQ(dut.error().violations[1].pointer, "/bodies/0/shape/triangles/7/0");
}

// Non-finite vertices are rejected by pointer.
TEST(AnalyzeMeshTest, RejectsNonFiniteVertices) {
  TriangleMesh mesh = UnitCube();
  mesh.vertices[3].y() = std::nan("");
  Result<MeshReport> dut = AnalyzeMesh(mesh);
  ASSERT_FALSE(dut);
  EXPECT_EQ(dut.error().violations.at(0).pointer, "/vertices/3/1");
}

// OBJ quads are fan-triangulated; texture/normal references and negative indices work.
TEST(ParseObjTest, ParsesCubeWithQuadsAndNegativeIndices) {
  Result<TriangleMesh> dut = ParseObj(CubeObj());
  ASSERT_TRUE(dut) << dut.error().ToString();
  EXPECT_EQ(dut->vertices.size(), 8u);
  EXPECT_EQ(dut->triangles.size(), 12u);
  Result<MeshReport> report = AnalyzeMesh(*dut);
  ASSERT_TRUE(report);
  EXPECT_TRUE(report->watertight);
  EXPECT_NEAR(report->signed_volume, 1.0, 1e-12);
  EXPECT_EQ(dut->triangles[8], (std::array<int, 3>{0, 4, 6}));
}

// OBJ errors carry the line number.
TEST(ParseObjTest, ReportsLineNumbers) {
  const std::string head = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  struct Case {
    std::string text;
    std::string line;
  } cases[] = {
      {head + "f 1 2 4\n", "line 4"},               // forward reference
      {head + "f 0 1 2\n", "line 4"},               // 0 is not an OBJ index
      {head + "f -4 1 2\n", "line 4"},              // before the first vertex
      {head + "f 1 2\n", "line 4"},                 // too few corners
      {head + "v 1 nan 0\n", "line 4"},             // NaN literal
      {head + "v 1e400 0 0\nf 1 2 3\n", "line 4"},  // overflow
      {"v 1 2\n", "line 1"},                        // too few coordinates
      {head + "\nf 1 2 x\n", "line 5"},             // garbage
      {head, "no faces"},
  };
  for (const Case& c : cases) {
    Result<TriangleMesh> dut = ParseObj(c.text);
    ASSERT_FALSE(dut) << c.text;
    EXPECT_NE(dut.error().message.find(c.line), std::string::npos)
        << c.text << " -> " << dut.error().message;
  }
}

// ASCII STL with facet records becomes an indexed mesh with welded vertices.
TEST(ParseStlTest, ParsesAsciiAndWeldsVertices) {
  const TriangleMesh cube = UnitCube();
  std::string text = "solid cube exported by hand\n";
  for (const auto& t : cube.triangles) {
    text += "  facet normal 0 0 0\n    outer loop\n";
    for (int c = 0; c < 3; ++c) {
      const auto& v = cube.vertices[t[c]];
      text += "      vertex " + std::to_string(v.x()) + " " + std::to_string(v.y()) + " " +
              std::to_string(v.z()) + "\n";
    }
    text += "    endloop\n  endfacet\n";
  }
  text += "endsolid cube\n";
  Result<TriangleMesh> dut = ParseStl(text);
  ASSERT_TRUE(dut) << dut.error().ToString();
  EXPECT_EQ(dut->vertices.size(), 8u);
  EXPECT_EQ(dut->triangles.size(), 12u);
  Result<MeshReport> report = AnalyzeMesh(*dut);
  ASSERT_TRUE(report);
  EXPECT_TRUE(report->watertight);
  EXPECT_NEAR(report->signed_volume, 1.0, 1e-12);
}

// ASCII STL errors name the line.
TEST(ParseStlTest, AsciiErrorsNameTheLine) {
  Result<TriangleMesh> dut = ParseStl(
      "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 nan 0\nvertex 0 1 0\n"
      "endloop\nendfacet\nendsolid\n");
  ASSERT_FALSE(dut);
  EXPECT_NE(dut.error().message.find("line 5"), std::string::npos) << dut.error().message;
  EXPECT_FALSE(ParseStl("solid x\nendsolid x\n"));
  EXPECT_FALSE(ParseStl("solid x\nfacet normal 0 0 1\nouter loop\n"));
}

// Binary STL is found by the size rule, even when its header starts with "solid".
TEST(ParseStlTest, ParsesBinaryEvenWithSolidHeader) {
  for (const std::string header : {"binary stl", "solid but really binary"}) {
    Result<TriangleMesh> dut = ParseStl(BinaryStl(UnitCube(), header));
    ASSERT_TRUE(dut) << header << ": " << dut.error().ToString();
    EXPECT_EQ(dut->vertices.size(), 8u);
    EXPECT_EQ(dut->triangles.size(), 12u);
    Result<MeshReport> report = AnalyzeMesh(*dut);
    ASSERT_TRUE(report);
    EXPECT_TRUE(report->watertight);
  }
}

// Binary STL with a wrong count, a NaN coordinate or no triangles is rejected.
TEST(ParseStlTest, RejectsBadBinary) {
  std::string bytes = BinaryStl(UnitCube(), "x");
  EXPECT_FALSE(ParseStl(bytes.substr(0, bytes.size() - 1)));
  std::string nan_bytes = bytes;
  const float nan = std::nanf("");
  std::memcpy(nan_bytes.data() + 84 + 12 + 4, &nan, 4);
  Result<TriangleMesh> dut = ParseStl(nan_bytes);
  ASSERT_FALSE(dut);
  EXPECT_NE(dut.error().message.find("non-finite"), std::string::npos);
  EXPECT_FALSE(ParseStl(BinaryStl(TriangleMesh{}, "empty")));
  EXPECT_FALSE(ParseStl("tiny"));
}

// ParseMesh sniffs the format or honours the one it is given.
TEST(ParseMeshTest, SniffsFormat) {
  EXPECT_EQ(ParseMesh(CubeObj())->triangles.size(), 12u);
  EXPECT_EQ(ParseMesh(BinaryStl(UnitCube(), "solid"))->triangles.size(), 12u);
  EXPECT_EQ(ParseMesh(CubeObj(), "OBJ")->triangles.size(), 12u);
  EXPECT_FALSE(ParseMesh(CubeObj(), "stl"));
  EXPECT_FALSE(ParseMesh(CubeObj(), "ply"));
}

// Vertices no face uses are dropped and the faces renumbered: they carry no geometry, would
// widen the convex hull, and a file of stray vertices would otherwise cost their memory.
TEST(ParseObjTest, UnusedVerticesAreDropped) {
  auto mesh = ParseObj(
      "v 9 9 9\nv 0 0 0\nv 1 0 0\nv 7 7 7\nv 0 1 0\nv 0 0 1\nv 5 5 5\n"
      "f 2 5 3\nf 2 3 6\nf 2 6 5\nf 3 5 6\n");
  ASSERT_TRUE(mesh.has_value()) << mesh.error().ToString();
  ASSERT_EQ(mesh->vertices.size(), 4u);
  EXPECT_EQ(mesh->vertices[0], Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(mesh->vertices[1], Eigen::Vector3d(1, 0, 0));
  EXPECT_EQ(mesh->vertices[2], Eigen::Vector3d(0, 1, 0));
  EXPECT_EQ(mesh->vertices[3], Eigen::Vector3d(0, 0, 1));
  ASSERT_EQ(mesh->triangles.size(), 4u);
  EXPECT_EQ(mesh->triangles[0], (std::array<int, 3>{0, 2, 1}));
  EXPECT_EQ(mesh->triangles[3], (std::array<int, 3>{1, 2, 3}));
  EXPECT_TRUE(AnalyzeMesh(*mesh)->watertight);
}

// Limits are checked while parsing, at the record that crosses them.
TEST(ParseObjTest, LimitsStopTheParseAtTheLineThatCrossesThem) {
  MeshLimits two;
  two.max_triangles = 2;
  auto pentagon = ParseObj("v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\nf 1 2 3 4 5\n", two);
  ASSERT_FALSE(pentagon.has_value());
  EXPECT_NE(pentagon.error().ToString().find("line 6"), std::string::npos)
      << pentagon.error().ToString();
  EXPECT_NE(pentagon.error().ToString().find("more than 2 triangles"), std::string::npos);
  MeshLimits one;
  one.max_triangles = 1;
  auto vertices = ParseObj("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\n", one);
  ASSERT_FALSE(vertices.has_value());
  EXPECT_NE(vertices.error().ToString().find("line 4"), std::string::npos)
      << vertices.error().ToString();
  EXPECT_TRUE(ParseObj("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n", one).has_value());
  // A binary STL whose header announces more triangles than allowed is refused before reading.
  std::string stl(84 + 50 * 2, '\0');
  stl[80] = 2;
  EXPECT_FALSE(ParseStl(stl, one).has_value());
}

}  // namespace
}  // namespace dismantle
