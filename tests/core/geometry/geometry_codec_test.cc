// Tests of the SceneGeometry codec: a round trip is bit-identical (primitives and the ASAP
// beam's convex pieces), and every kind of bad blob is refused rather than trusted.

#include "core/geometry/geometry_codec.h"

#include <cstdint>
#include <cstring>
#include <string>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "core/geometry/body_geometry.h"
#include "tests/support/scene_families.h"
#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

bool SameBits(double a, double b) {
  return std::memcmp(&a, &b, sizeof(double)) == 0;
}

bool SameBits(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return SameBits(a.x(), b.x()) && SameBits(a.y(), b.y()) && SameBits(a.z(), b.z());
}

// Field by field, doubles compared by their bits.
void ExpectIdentical(const SceneGeometry& a, const SceneGeometry& b) {
  ASSERT_EQ(a.bodies.size(), b.bodies.size());
  for (size_t i = 0; i < a.bodies.size(); ++i) {
    const BodyGeometry& x = a.bodies[i];
    const BodyGeometry& y = b.bodies[i];
    EXPECT_TRUE(SameBits(x.center, y.center) && SameBits(x.radius, y.radius) &&
                SameBits(x.size, y.size))
        << "body " << i;
    ASSERT_EQ(x.spheres.size(), y.spheres.size());
    for (size_t s = 0; s < x.spheres.size(); ++s) {
      EXPECT_TRUE(SameBits(x.spheres[s].center, y.spheres[s].center) &&
                  SameBits(x.spheres[s].radius, y.spheres[s].radius));
    }
    ASSERT_EQ(x.pieces.size(), y.pieces.size());
    for (size_t k = 0; k < x.pieces.size(); ++k) {
      const ConvexPolytope& p = x.pieces[k];
      const ConvexPolytope& q = y.pieces[k];
      ASSERT_EQ(p.vertices.size(), q.vertices.size());
      for (size_t v = 0; v < p.vertices.size(); ++v)
        EXPECT_TRUE(SameBits(p.vertices[v], q.vertices[v]));
      ASSERT_EQ(p.faces.size(), q.faces.size());
      for (size_t f = 0; f < p.faces.size(); ++f) {
        EXPECT_EQ(p.faces[f].loop, q.faces[f].loop);
        EXPECT_TRUE(SameBits(p.faces[f].normal, q.faces[f].normal) &&
                    SameBits(p.faces[f].offset, q.faces[f].offset));
      }
      EXPECT_EQ(p.edges, q.edges);
      EXPECT_TRUE(SameBits(p.centroid, q.centroid) && SameBits(p.radius, q.radius));
    }
  }
}

Scene PrimitiveScene() {
  Scene scene;
  scene.bodies.push_back(testing::MakeBox(1, {0.1, 0.2, 0.3}, {0, 0, 0.15}));
  scene.bodies.push_back(testing::MakeCylinder(2, 0.05, 0.2, {0.3, 0, 0.1}));
  scene.bodies.push_back(testing::MakeMeshBox(3, {0.1, 0.1, 0.1}, {0.6, 0, 0.05}));
  return scene;
}

// Rewrites the trailing checksum so that a deliberate change is seen by the later checks.
void Reseal(std::string* blob) {
  uint64_t hash = 1469598103934665603ULL;
  for (size_t i = 0; i + 8 < blob->size(); ++i) {
    hash ^= static_cast<unsigned char>((*blob)[i]);
    hash *= 1099511628211ULL;
  }
  for (int i = 0; i < 8; ++i)
    (*blob)[blob->size() - 8 + i] = static_cast<char>((hash >> (8 * i)) & 0xff);
}

// Boxes, cylinders and a mesh box: the decoded geometry equals the original to the bit, and
// encoding it again gives the same bytes.
TEST(GeometryCodecTest, PrimitiveRoundTripIsBitIdentical) {
  auto geometry = BuildSceneGeometry(PrimitiveScene());
  ASSERT_TRUE(geometry.has_value());
  const std::string blob = EncodeSceneGeometry(**geometry);
  auto dut = DecodeSceneGeometry(blob);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  ExpectIdentical(**geometry, *dut);
  EXPECT_EQ(EncodeSceneGeometry(*dut), blob);
}

// The ASAP beam's 61 convex pieces survive a round trip to the bit.
TEST(GeometryCodecTest, AsapBeamRoundTripIsBitIdentical) {
  auto scene = testing::LoadExample("asap_beam.json");
  ASSERT_TRUE(scene.has_value()) << scene.error().ToString();
  auto geometry = BuildSceneGeometry(*scene);
  ASSERT_TRUE(geometry.has_value());
  const std::string blob = EncodeSceneGeometry(**geometry);
  auto dut = DecodeSceneGeometry(blob);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  ExpectIdentical(**geometry, *dut);
  EXPECT_EQ(EncodeSceneGeometry(*dut), blob);
}

// Wrong magic, another format, a flipped byte, truncation, trailing bytes and a face index out
// of range (with a valid checksum) are all refused.
TEST(GeometryCodecTest, BadBlobsAreRefused) {
  auto geometry = BuildSceneGeometry(PrimitiveScene());
  ASSERT_TRUE(geometry.has_value());
  const std::string good = EncodeSceneGeometry(**geometry);
  ASSERT_TRUE(DecodeSceneGeometry(good).has_value());

  EXPECT_FALSE(DecodeSceneGeometry("").has_value());
  EXPECT_FALSE(DecodeSceneGeometry("DGEO").has_value());
  std::string magic = good;
  magic[0] = 'X';
  EXPECT_EQ(DecodeSceneGeometry(magic).error().code, ErrorCode::kInvalidArgument);

  std::string old_format = good;
  old_format[4] = static_cast<char>(kSceneGeometryFormat + 1);
  Reseal(&old_format);
  EXPECT_EQ(DecodeSceneGeometry(old_format).error().code, ErrorCode::kFailedPrecondition);

  std::string flipped = good;
  flipped[good.size() / 2] ^= 0x40;
  EXPECT_EQ(DecodeSceneGeometry(flipped).error().code, ErrorCode::kInvalidArgument);

  std::string truncated = good.substr(0, good.size() - 20);
  Reseal(&truncated);
  EXPECT_EQ(DecodeSceneGeometry(truncated).error().code, ErrorCode::kInvalidArgument);

  std::string trailing = good.substr(0, good.size() - 8) + std::string(4, '\0') + "12345678";
  Reseal(&trailing);
  EXPECT_EQ(DecodeSceneGeometry(trailing).error().code, ErrorCode::kInvalidArgument);

  // The first piece's first face index: after "DGEO", format, body count, piece count, vertex
  // count, 8 vertices of 24 bytes, face count and loop size.
  std::string bad_index = good;
  const size_t at = 4 + 4 + 4 + 4 + 4 + 8 * 24 + 4 + 4;
  ASSERT_EQ(static_cast<unsigned char>(bad_index[at + 3]), 0u);
  bad_index[at + 2] = 0x10;  // index 1,048,576+: beyond the 8 vertices
  Reseal(&bad_index);
  EXPECT_EQ(DecodeSceneGeometry(bad_index).error().code, ErrorCode::kInvalidArgument);
}

// The options key tells apart every option that changes geometry and nothing else.
TEST(GeometryCodecTest, OptionsKeyNamesEveryOption) {
  GeometryOptions a;
  GeometryOptions b;
  EXPECT_EQ(GeometryOptionsKey(a), GeometryOptionsKey(b));
  b.cylinder_sides = 24;
  EXPECT_NE(GeometryOptionsKey(a), GeometryOptionsKey(b));
  b = a;
  b.simplify_angle_deg = 10.0;
  EXPECT_NE(GeometryOptionsKey(a), GeometryOptionsKey(b));
  b = a;
  b.decomposition.max_concavity = 0.02;
  EXPECT_NE(GeometryOptionsKey(a), GeometryOptionsKey(b));
  EXPECT_NE(GeometryOptionsKey(a).find("geometry-v" + std::to_string(kGeometryAlgorithmVersion)),
            std::string::npos);
}

}  // namespace
}  // namespace dismantle
