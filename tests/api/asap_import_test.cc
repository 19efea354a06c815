#include "api/asap_import.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "api/scene_json.h"
#include "core/scene/mass_properties.h"

namespace dismantle {
namespace {

constexpr double kPi = 3.14159265358979323846;
const std::string kAsapDir = DISMANTLE_SHARED_DATA_DIR "/asap_beam_assembly/";

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

// Resolves "file" references by reading and parsing the file (ids are not supported).
Result<std::shared_ptr<const TriangleMesh>> FileResolver(const MeshRef& ref) {
  if (ref.kind != MeshRef::Kind::kFile) return FailField(ref.pointer, "only files here");
  const std::string bytes = ReadFile(ref.value);
  if (bytes.empty()) return FailField(ref.pointer, "cannot read " + ref.value);
  Result<TriangleMesh> mesh = ParseMesh(bytes);
  if (!mesh) return FailField(ref.pointer, mesh.error().message);
  return std::make_shared<const TriangleMesh>(std::move(*mesh));
}

// The five ASAP beam parts are closed, outward-oriented meshes of plausible size.
TEST(AsapBeamTest, MeshesAreWatertight) {
  for (const char* part : {"0", "1", "2", "3", "6"}) {
    SCOPED_TRACE(part);
    const std::string bytes = ReadFile(kAsapDir + part + ".obj");
    ASSERT_FALSE(bytes.empty());
    Result<TriangleMesh> mesh = ParseObj(bytes);
    ASSERT_TRUE(mesh) << mesh.error().ToString();
    Result<MeshReport> report = AnalyzeMesh(*mesh);
    ASSERT_TRUE(report) << report.error().ToString();
    EXPECT_TRUE(report->watertight)
        << report->boundary_edges << " boundary, " << report->non_manifold_edges
        << " non-manifold, " << report->inconsistent_edges << " inconsistent";
    EXPECT_EQ(report->degenerate_triangles, 0);
    EXPECT_GT(report->signed_volume, 0.0);
    Result<MassProperties> volume = MeshVolumeProperties(*mesh);
    ASSERT_TRUE(volume) << volume.error().ToString();
    // Beams of 1.27 cm stock: some cm^3, far below a solid 8 cm cube.
    EXPECT_GT(volume->mass, 1.0);
    EXPECT_LT(volume->mass, 500.0);
  }
}

// The imported config is a 5-body scene that validates, with ASAP's Euler angles as rpy.
TEST(AsapBeamTest, ImportGivesValidScene) {
  AsapImportOptions options;
  options.mesh_prefix = kAsapDir;
  options.fixed_ids = {6};
  Result<std::string> text = ImportAsapAssembly(ReadFile(kAsapDir + "config.json"), options);
  ASSERT_TRUE(text) << text.error().ToString();
  Result<Scene> scene = ParseScene(*text, FileResolver);
  ASSERT_TRUE(scene) << scene.error().ToString();
  ASSERT_EQ(scene->bodies.size(), 5u);
  const std::vector<int> ids = {0, 1, 2, 3, 6};
  for (size_t i = 0; i < ids.size(); ++i) {
    const Body& body = scene->bodies[i];
    EXPECT_EQ(body.id, ids[i]);
    EXPECT_EQ(body.name, "part " + std::to_string(ids[i]));
    EXPECT_EQ(body.fixed, ids[i] == 6);
    EXPECT_EQ(body.density, 700.0);
    EXPECT_EQ(body.friction, 0.5);
    EXPECT_EQ(std::get<MeshShape>(body.shape).scale, 0.01);
    // A few cm^3 of wood: grams.
    EXPECT_GT(body.mass_properties.mass, 0.001);
    EXPECT_LT(body.mass_properties.mass, 1.0);
  }
  const Body& two = scene->bodies[2];
  EXPECT_NEAR((two.X_WB.p - Eigen::Vector3d(0.122424, 0.038152, 0.038614)).norm(), 0.0, 1e-12);
  const Eigen::Matrix3d Rz =
      Eigen::AngleAxisd(-kPi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LE((two.X_WB.q.toRotationMatrix() - Rz).cwiseAbs().maxCoeff(), 1e-6);
  // Scaled to metres: the 3-inch beams are 7.62 cm long.
  const TriangleMesh& mesh = *std::get<MeshShape>(scene->bodies[0].shape).mesh;
  Eigen::Vector3d lo = mesh.vertices[0], hi = lo;
  for (const auto& v : mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  EXPECT_NEAR((hi - lo).maxCoeff(), 0.0762, 1e-4);
}

// Each checked-in example is the importer's output for the shared data, and it validates.
TEST(AsapBeamTest, ExamplesMatchImporter) {
  for (const bool fixed_base : {false, true}) {
    SCOPED_TRACE(fixed_base);
    AsapImportOptions options;
    options.mesh_prefix = "../../shared/data/asap_beam_assembly/";
    options.name =
        fixed_base ? "ASAP beam assembly, base fixed" : "ASAP beam assembly (CAD, 5 parts)";
    if (fixed_base) options.fixed_ids = {6};
    Result<std::string> text = ImportAsapAssembly(ReadFile(kAsapDir + "config.json"), options);
    ASSERT_TRUE(text);
    const std::string path = std::string(DISMANTLE_SOURCE_DIR) + "/examples/" +
                             (fixed_base ? "asap_beam_fixed_base.json" : "asap_beam.json");
    EXPECT_EQ(ReadFile(path), *text + "\n") << path;
    // The relative prefix is resolved against the examples folder.
    MeshResolver relative = [](const MeshRef& ref) {
      MeshRef copy = ref;
      copy.value = std::string(DISMANTLE_SOURCE_DIR) + "/examples/" + ref.value;
      return FileResolver(copy);
    };
    Result<Scene> scene = ParseScene(*text, relative);
    ASSERT_TRUE(scene) << scene.error().ToString();
    EXPECT_EQ(scene->bodies.back().fixed, fixed_base);
  }
}

// Malformed configs are rejected by pointer.
TEST(AsapImportTest, RejectsBadConfigs) {
  struct Case {
    const char* text;
    const char* pointer;
  } cases[] = {{"[]", ""},
               {"{}", ""},
               {R"({"a": {"final_state": [0, 0, 0, 0, 0, 0]}})", "/a"},
               {R"({"1": {"initial_state": [0, 0, 0, 0, 0, 0]}})", "/1/final_state"},
               {R"({"1": {"final_state": [0, 0, 0, 0, 0]}})", "/1/final_state"},
               {R"({"1": {"final_state": [0, 0, "x", 0, 0, 0]}})", "/1/final_state"},
               {"{", ""}};
  for (const Case& c : cases) {
    Result<std::string> dut = ImportAsapAssembly(c.text, {});
    ASSERT_FALSE(dut) << c.text;
    ASSERT_FALSE(dut.error().violations.empty()) << c.text;
    EXPECT_EQ(dut.error().violations[0].pointer, c.pointer) << c.text;
  }
}

}  // namespace
}  // namespace dismantle
