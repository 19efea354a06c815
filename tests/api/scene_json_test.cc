#include "api/scene_json.h"

#include <cmath>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace dismantle {
namespace {

std::shared_ptr<const TriangleMesh> UnitCube() {
  auto mesh = std::make_shared<TriangleMesh>();
  for (int i = 0; i < 8; ++i) {
    mesh->vertices.push_back(Eigen::Vector3d(i & 1, (i >> 1) & 1, (i >> 2) & 1) -
                             Eigen::Vector3d::Constant(0.5));
  }
  mesh->triangles = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                     {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  return mesh;
}

// Resolves "cube" (by id or file) to the unit cube; everything else is not found.
Result<std::shared_ptr<const TriangleMesh>> CubeResolver(const MeshRef& ref) {
  if (ref.value == "cube" || ref.value == "cube.obj") return UnitCube();
  return Fail(ErrorCode::kNotFound, "no mesh " + ref.value, {{ref.pointer, "not found"}});
}

const char* kEveryShape = R"({
  "version": 1, "name": "every shape", "gravity": [0, 0, -9.8],
  "ground": {"height": -0.5, "friction": 0.4},
  "bodies": [
    {"id": 1, "name": "box", "shape": {"type": "box", "size": [0.1, 0.2, 0.3]},
     "pose": {"position": [0, 0, 0.15], "rpy": [0.1, 0.2, 0.3]}, "density": 700},
    {"id": 2, "shape": {"type": "sphere", "radius": 0.05},
     "pose": {"position": [1, 0, 0.05], "orientation": [0.5, 0.5, 0.5, 0.5]}, "mass": 0.2},
    {"id": 3, "shape": {"type": "cylinder", "radius": 0.05, "length": 0.4}, "mass": 1.5,
     "inertia": [0.02, 0.02, 0.002, 0, 0, 0], "center_of_mass": [0, 0, 0.01], "friction": 0.9},
    {"id": 4, "shape": {"type": "mesh", "mesh": "cube", "scale": 0.1}, "fixed": true},
    {"id": 5, "shape": {"type": "mesh", "file": "cube.obj", "scale": 0.2}},
    {"id": 6, "shape": {"type": "mesh", "scale": 0.5,
       "vertices": [[0,0,0],[1,0,0],[0,1,0],[0,0,1]],
       "triangles": [[0,2,1],[0,1,3],[0,3,2],[1,2,3]]}},
    {"id": 7, "shape": {"type": "compound", "parts": [
       {"shape": {"type": "box", "size": [0.1, 0.1, 0.1]},
        "pose": {"position": [-0.05, 0, 0]}},
       {"shape": {"type": "mesh", "mesh": "cube", "scale": 0.1},
        "pose": {"position": [0.05, 0, 0], "rpy": [0, 0, 1.5707963267948966]}}]}}
  ],
  "demonstrations": [[1, 2, 3], [3, 2, 1, 5]]
})";

void ExpectSameMesh(const MeshShape& a, const MeshShape& b) {
  EXPECT_EQ(a.mesh_id, b.mesh_id);
  EXPECT_EQ(a.file, b.file);
  EXPECT_EQ(a.scale, b.scale);
  ASSERT_TRUE(a.mesh && b.mesh);
  EXPECT_EQ(a.mesh->vertices, b.mesh->vertices);
  EXPECT_EQ(a.mesh->triangles, b.mesh->triangles);
}

void ExpectSamePrimitive(const PrimitiveShape& a, const PrimitiveShape& b) {
  ASSERT_EQ(a.index(), b.index());
  if (auto* x = std::get_if<BoxShape>(&a)) {
    EXPECT_EQ(x->size, std::get<BoxShape>(b).size);
  }
  if (auto* x = std::get_if<SphereShape>(&a)) {
    EXPECT_EQ(x->radius, std::get<SphereShape>(b).radius);
  }
  if (auto* x = std::get_if<CylinderShape>(&a)) {
    EXPECT_EQ(x->radius, std::get<CylinderShape>(b).radius);
    EXPECT_EQ(x->length, std::get<CylinderShape>(b).length);
  }
  if (auto* x = std::get_if<MeshShape>(&a)) ExpectSameMesh(*x, std::get<MeshShape>(b));
}

// The non-compound alternatives of a Shape, as a PrimitiveShape.
PrimitiveShape AsPrimitive(const Shape& shape) {
  if (auto* x = std::get_if<BoxShape>(&shape)) return *x;
  if (auto* x = std::get_if<SphereShape>(&shape)) return *x;
  if (auto* x = std::get_if<CylinderShape>(&shape)) return *x;
  return std::get<MeshShape>(shape);
}

void ExpectSamePose(const Pose& a, const Pose& b) {
  EXPECT_EQ(a.p, b.p);
  EXPECT_EQ(a.q.coeffs(), b.q.coeffs());
}

void ExpectSameScene(const Scene& a, const Scene& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.gravity, b.gravity);
  EXPECT_EQ(a.ground.enabled, b.ground.enabled);
  EXPECT_EQ(a.ground.height, b.ground.height);
  EXPECT_EQ(a.ground.friction, b.ground.friction);
  EXPECT_EQ(a.demonstrations, b.demonstrations);
  ASSERT_EQ(a.bodies.size(), b.bodies.size());
  for (size_t i = 0; i < a.bodies.size(); ++i) {
    SCOPED_TRACE("body " + std::to_string(i));
    const Body& x = a.bodies[i];
    const Body& y = b.bodies[i];
    EXPECT_EQ(x.id, y.id);
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.density, y.density);
    EXPECT_EQ(x.mass, y.mass);
    EXPECT_EQ(x.p_BoBcm, y.p_BoBcm);
    EXPECT_EQ(x.inertia, y.inertia);
    EXPECT_EQ(x.friction, y.friction);
    EXPECT_EQ(x.fixed, y.fixed);
    ExpectSamePose(x.X_WB, y.X_WB);
    EXPECT_EQ(x.mass_properties.mass, y.mass_properties.mass);
    EXPECT_EQ(x.mass_properties.p_BoBcm, y.mass_properties.p_BoBcm);
    EXPECT_EQ(x.mass_properties.I_Bcm, y.mass_properties.I_Bcm);
    ASSERT_EQ(x.shape.index(), y.shape.index());
    if (auto* c = std::get_if<CompoundShape>(&x.shape)) {
      const auto& d = std::get<CompoundShape>(y.shape);
      ASSERT_EQ(c->parts.size(), d.parts.size());
      for (size_t k = 0; k < c->parts.size(); ++k) {
        ExpectSamePrimitive(c->parts[k].shape, d.parts[k].shape);
        ExpectSamePose(c->parts[k].X_BP, d.parts[k].X_BP);
      }
    } else {
      ExpectSamePrimitive(AsPrimitive(x.shape), AsPrimitive(y.shape));
    }
  }
}

// Every shape parses, and the normalised output parses back to an equal scene.
TEST(SceneJsonTest, RoundTripsEveryShape) {
  Result<Scene> first = ParseScene(kEveryShape, CubeResolver);
  ASSERT_TRUE(first) << first.error().ToString();
  ASSERT_EQ(first->bodies.size(), 7u);
  const std::string text = SceneToJson(*first, 2);
  Result<Scene> second = ParseScene(text, CubeResolver);
  ASSERT_TRUE(second) << second.error().ToString() << "\n" << text;
  ExpectSameScene(*first, *second);
  // And the output is a fixed point.
  EXPECT_EQ(SceneToJson(*second, 2), text);
  EXPECT_EQ(SceneToJson(*second), SceneToJson(*first));
}

// Values as written: shapes, scales, explicit mass properties, ground and demonstrations.
TEST(SceneJsonTest, ParsesFieldsAsWritten) {
  Result<Scene> dut = ParseScene(kEveryShape, CubeResolver);
  ASSERT_TRUE(dut) << dut.error().ToString();
  EXPECT_EQ(dut->name, "every shape");
  EXPECT_EQ(dut->gravity, Eigen::Vector3d(0, 0, -9.8));
  EXPECT_EQ(dut->ground.height, -0.5);
  EXPECT_EQ(dut->ground.friction, 0.4);
  EXPECT_EQ(dut->demonstrations.size(), 2u);
  const auto& bodies = dut->bodies;
  EXPECT_NEAR(bodies[0].mass_properties.mass, 700 * 0.006, 1e-12);
  EXPECT_EQ(bodies[1].mass_properties.mass, 0.2);
  EXPECT_EQ(bodies[2].mass_properties.I_Bcm(2, 2), 0.002);
  EXPECT_EQ(bodies[2].mass_properties.p_BoBcm, Eigen::Vector3d(0, 0, 0.01));
  EXPECT_EQ(bodies[2].friction, 0.9);
  const auto& ref = std::get<MeshShape>(bodies[3].shape);
  EXPECT_EQ(ref.mesh_id, "cube");
  EXPECT_EQ(ref.scale, 0.1);
  EXPECT_NEAR(ref.mesh->vertices[7].x(), 0.05, 1e-17);  // stored scaled
  EXPECT_TRUE(bodies[3].fixed);
  EXPECT_NEAR(bodies[3].mass_properties.mass, 1.0, 1e-12);  // 1000 kg/m^3 * (0.1 m)^3
  EXPECT_EQ(std::get<MeshShape>(bodies[4].shape).file, "cube.obj");
  const auto& inl = std::get<MeshShape>(bodies[5].shape);
  EXPECT_EQ(inl.scale, 1.0);  // applied to the vertices
  EXPECT_EQ(inl.mesh->vertices[1].x(), 0.5);
  EXPECT_NEAR(bodies[5].mass_properties.mass, 1000 * 0.125 / 6, 1e-12);
  const auto& compound = std::get<CompoundShape>(bodies[6].shape);
  EXPECT_EQ(compound.parts.size(), 2u);
  EXPECT_NEAR(bodies[6].mass_properties.mass, 2.0, 1e-12);
}

// rpy and the equivalent quaternion give the same rotation: R = Rz(yaw) Ry(pitch) Rx(roll).
TEST(SceneJsonTest, RpyMatchesQuaternion) {
  const Eigen::Quaterniond q = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitX());
  const std::string body =
      R"("shape": {"type": "sphere", "radius": 0.1}, "pose": {"position": [0,0,1], )";
  const std::string rpy = R"({"bodies": [{"id": 0, )" + body + R"("rpy": [1.1, -0.2, 0.3]}}]})";
  char quat[256];
  std::snprintf(quat, sizeof quat, R"("orientation": [%.17g, %.17g, %.17g, %.17g]}}]})", q.w(),
                q.x(), q.y(), q.z());
  Result<Scene> a = ParseScene(rpy, nullptr);
  Result<Scene> b = ParseScene(R"({"bodies": [{"id": 0, )" + body + quat, nullptr);
  ASSERT_TRUE(a) << a.error().ToString();
  ASSERT_TRUE(b) << b.error().ToString();
  EXPECT_LE((a->bodies[0].X_WB.q.toRotationMatrix() - q.toRotationMatrix()).norm(), 1e-15);
  EXPECT_LE((b->bodies[0].X_WB.q.toRotationMatrix() - q.toRotationMatrix()).norm(), 1e-15);
}

// Omitted fields take their documented defaults.
TEST(SceneJsonTest, Defaults) {
  Result<Scene> dut =
      ParseScene(R"({"bodies": [{"id": 3, "shape": {"type": "box", "size": [1, 1, 1]}}]})", {});
  ASSERT_TRUE(dut) << dut.error().ToString();
  EXPECT_EQ(dut->name, "");
  EXPECT_EQ(dut->gravity, Eigen::Vector3d(0, 0, -9.81));
  EXPECT_TRUE(dut->ground.enabled);
  EXPECT_EQ(dut->ground.height, 0.0);
  EXPECT_EQ(dut->ground.friction, 0.6);
  EXPECT_TRUE(dut->demonstrations.empty());
  const Body& body = dut->bodies[0];
  EXPECT_EQ(body.name, "");
  EXPECT_EQ(body.X_WB.p, Eigen::Vector3d::Zero());
  EXPECT_EQ(body.X_WB.q.coeffs(), Eigen::Quaterniond::Identity().coeffs());
  EXPECT_EQ(body.friction, 0.6);
  EXPECT_FALSE(body.fixed);
  EXPECT_EQ(body.density, 1000.0);
  EXPECT_EQ(body.mass_properties.mass, 1000.0);

  Result<Scene> no_ground = ParseScene(
      R"({"ground": false, "bodies": [{"id": 3, "shape": {"type": "box", "size": [1, 1, 1]}}]})",
      {});
  ASSERT_TRUE(no_ground);
  EXPECT_FALSE(no_ground->ground.enabled);
  const std::string text = SceneToJson(*no_ground);
  EXPECT_NE(text.find(R"("ground":false)"), std::string::npos) << text;
}

// A string with a NUL is refused naming it in an upload (the PostgreSQL store cannot hold
// one), and read back from a store that kept it (SQLite, before uploads refused it).
TEST(SceneJsonTest, NulInAStringIsRefusedOnUploadAndReadWhenStored) {
  const std::string text = R"({"name": "a\u0000b", "bodies": [{"id": 3, "name": "x\u0000", )"
                           R"("shape": {"type": "box", "size": [1, 1, 1]}}]})";
  Result<Scene> upload = ParseScene(text, {});
  ASSERT_FALSE(upload);
  ASSERT_FALSE(upload.error().violations.empty());
  EXPECT_EQ(upload.error().violations[0].pointer, "/name");
  EXPECT_NE(upload.error().violations[0].detail.find("NUL"), std::string::npos);
  Result<Scene> stored = ParseScene(text, {}, {}, /*stored=*/true);
  ASSERT_TRUE(stored) << stored.error().ToString();
  EXPECT_EQ(stored->name, std::string("a\0b", 3));
  EXPECT_EQ(stored->bodies[0].name, std::string("x\0", 2));
}

// The normalised output spells out every field, with the computed mass properties.
TEST(SceneJsonTest, OutputIsExplicit) {
  Result<Scene> dut =
      ParseScene(R"({"bodies": [{"id": 3, "shape": {"type": "box", "size": [1, 2, 3]}}]})", {});
  ASSERT_TRUE(dut);
  const std::string text = SceneToJson(*dut);
  for (const char* field :
       {R"("version":1)", R"("gravity":[0.0,0.0,-9.81])", R"("ground":{"height":0.0)",
        R"("orientation":[1.0,0.0,0.0,0.0])", R"("density":1000.0)", R"("friction":0.6)",
        R"("fixed":false)", R"("mass_properties":{"mass":6000.0,"center_of_mass":[0.0,0.0,0.0])",
        R"("inertia":[6500.0,5000.0,2500.0,0.0,0.0,0.0])", R"("demonstrations":[])"}) {
    EXPECT_NE(text.find(field), std::string::npos) << field << " in " << text;
  }
}

// The resolver's errors are merged; without a resolver references are refused.
TEST(SceneJsonTest, ResolverErrorsAreMerged) {
  const std::string text =
      R"({"bodies": [{"id": 1, "shape": {"type": "mesh", "mesh": "nope"}},
                     {"id": 2, "shape": {"type": "mesh", "file": "nope.stl"}},
                     {"id": 3, "shape": {"type": "box", "size": [1, 1, -1]}}]})";
  Result<Scene> dut = ParseScene(text, CubeResolver);
  ASSERT_FALSE(dut);
  ASSERT_EQ(dut.error().violations.size(), 3u) << dut.error().ToString();
  EXPECT_EQ(dut.error().violations[0].pointer, "/bodies/0/shape/mesh");
  EXPECT_EQ(dut.error().violations[1].pointer, "/bodies/1/shape/file");
  EXPECT_EQ(dut.error().violations[2].pointer, "/bodies/2/shape/size/2");
  Result<Scene> unresolved = ParseScene(text, nullptr);
  ASSERT_FALSE(unresolved);
  EXPECT_EQ(unresolved.error().violations[0].pointer, "/bodies/0/shape/mesh");
}

// A syntax error names the byte where parsing stopped.
TEST(SceneJsonTest, SyntaxErrorGivesBytePosition) {
  Result<Scene> dut = ParseScene(R"({"bodies": [}  )", {});
  ASSERT_FALSE(dut);
  EXPECT_NE(dut.error().message.find("at byte 13"), std::string::npos) << dut.error().message;
}

// Duplicate keys are not silently resolved.
TEST(SceneJsonTest, RejectsDuplicateKeys) {
  Result<Scene> dut = ParseScene(
      R"({"bodies": [{"id": 1, "id": 2, "shape": {"type": "box", "size": [1, 1, 1]}}]})", {});
  ASSERT_FALSE(dut);
  EXPECT_EQ(dut.error().violations.at(0).pointer, "/bodies/0/id");
}

// Nesting up to 64 levels parses (to a type error); 65 is refused by the parser.
TEST(SceneJsonTest, DepthLimit) {
  auto nested = [](int depth) {
    return R"({"bodies": [{"id": 1, "shape": {"type": "box", "size": [1, 1, 1]}, "name": )" +
           std::string(depth - 3, '[') + std::string(depth - 3, ']') + "}]}";
  };
  Result<Scene> ok = ParseScene(nested(64), {});
  ASSERT_FALSE(ok);
  EXPECT_EQ(ok.error().violations.at(0).detail, "expected a string");
  Result<Scene> deep = ParseScene(nested(65), {});
  ASSERT_FALSE(deep);
  EXPECT_NE(deep.error().violations.at(0).detail.find("deeper than 64"), std::string::npos);
  EXPECT_FALSE(ParseScene(std::string(100000, '['), {}));
}

// DEMOS.json: an array of arrays of ids.
TEST(ParseDemonstrationsTest, ParsesAndRejects) {
  Result<std::vector<std::vector<int>>> dut = ParseDemonstrations("[[0, 1, 2], [2, 1, 0]]");
  ASSERT_TRUE(dut) << dut.error().ToString();
  EXPECT_EQ(*dut, (std::vector<std::vector<int>>{{0, 1, 2}, {2, 1, 0}}));
  EXPECT_TRUE(ParseDemonstrations("[]"));
  struct Case {
    const char* text;
    const char* pointer;
  } cases[] = {{"{}", ""},     {"[[0, 1], 3]", "/1"}, {"[[0, 1.5]]", "/0/1"},  {"[[0, 0]]", "/0/1"},
               {"[[]]", "/0"}, {"[[1e400]]", "/0/0"}, {"[[0, \"a\"]]", "/0/1"}};
  for (const Case& c : cases) {
    Result<std::vector<std::vector<int>>> bad = ParseDemonstrations(c.text);
    ASSERT_FALSE(bad) << c.text;
    EXPECT_EQ(bad.error().violations.at(0).pointer, c.pointer) << c.text;
  }
}

}  // namespace
}  // namespace dismantle
