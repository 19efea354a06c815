#include "tests/support/scene_files.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "api/scene_json.h"

namespace dismantle::testing {
namespace {

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace

std::string AsapDir() {
  return std::string(DISMANTLE_SHARED_DATA_DIR) + "/asap_beam_assembly";
}

Result<std::shared_ptr<const TriangleMesh>> LoadMeshFile(const std::string& path) {
  if (!std::filesystem::exists(path)) return Fail(ErrorCode::kNotFound, "no file " + path);
  auto mesh = ParseMesh(ReadText(path));
  if (!mesh) return tl::unexpected(mesh.error());
  return std::make_shared<const TriangleMesh>(std::move(*mesh));
}

Result<Scene> LoadSceneFile(const std::string& path) {
  if (!std::filesystem::exists(path)) return Fail(ErrorCode::kNotFound, "no file " + path);
  const std::filesystem::path base = std::filesystem::path(path).parent_path();
  return ParseScene(ReadText(path),
                    [&base](const MeshRef& ref) -> Result<std::shared_ptr<const TriangleMesh>> {
                      auto mesh = LoadMeshFile((base / ref.value).string());
                      if (!mesh) return FailField(ref.pointer, mesh.error().message);
                      return mesh;
                    });
}

Result<Scene> LoadExample(const std::string& name) {
  return LoadSceneFile(std::string(DISMANTLE_SOURCE_DIR) + "/examples/" + name);
}

Pose AsapAssembledPose(int part) {
  const nlohmann::json config = nlohmann::json::parse(ReadText(AsapDir() + "/config.json"));
  const std::vector<double> s = config.at(std::to_string(part)).at("final_state");
  return Pose{Eigen::Vector3d(s[0], s[1], s[2]), QuaternionFromRpy(s[3], s[4], s[5])};
}

}  // namespace dismantle::testing
