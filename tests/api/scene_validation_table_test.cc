// Table of invalid scenes (reliability.md T6): each bad input must be rejected with
// kInvalidArgument, and its first violation must name the exact JSON pointer.

#include <set>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "api/scene_json.h"
#include "tests/support/bad_scenes.h"

namespace dismantle {
namespace {

using testing::BadScene;
using testing::BadSceneBaselines;

std::shared_ptr<const TriangleMesh> Cube(bool open) {
  auto mesh = std::make_shared<TriangleMesh>();
  for (int i = 0; i < 8; ++i) {
    mesh->vertices.push_back(Eigen::Vector3d(i & 1, (i >> 1) & 1, (i >> 2) & 1) * 0.1);
  }
  mesh->triangles = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                     {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  if (open) mesh->triangles.pop_back();
  return mesh;
}

// "cube" is a closed 0.1 m cube, "open" the same with a missing triangle; others are not found.
Result<std::shared_ptr<const TriangleMesh>> Resolver(const MeshRef& ref) {
  if (ref.value == "cube") return Cube(false);
  if (ref.value == "open") return Cube(true);
  return Fail(ErrorCode::kNotFound, "no mesh " + ref.value, {{ref.pointer, "mesh not found"}});
}

// Every bad scene is rejected, and its first violation names the exact pointer.
TEST(SceneValidationTableTest, EveryBadInputNamesItsPointer) {
  const std::vector<BadScene> table = testing::BadSceneTable();
  ASSERT_GE(table.size(), 45u);
  for (const BadScene& c : table) {
    SCOPED_TRACE(c.what);
    Result<Scene> dut = ParseScene(c.json, Resolver);
    ASSERT_FALSE(dut) << c.json;
    EXPECT_EQ(dut.error().code, ErrorCode::kInvalidArgument);
    ASSERT_FALSE(dut.error().violations.empty()) << dut.error().ToString();
    EXPECT_EQ(dut.error().violations.front().pointer, c.pointer) << dut.error().ToString();
    EXPECT_FALSE(dut.error().violations.front().detail.empty());
  }
}

// The cases are distinct inputs.
TEST(SceneValidationTableTest, CasesAreDistinct) {
  const std::vector<BadScene> table = testing::BadSceneTable();
  std::set<std::string> texts;
  for (const BadScene& c : table)
    texts.insert(c.json);
  EXPECT_EQ(texts.size(), table.size());
}

// The valid building blocks of the table parse, so each case fails for its own reason.
TEST(SceneValidationTableTest, BaselinesAreValid) {
  for (const std::string& ok : BadSceneBaselines()) {
    Result<Scene> dut = ParseScene(ok, Resolver);
    EXPECT_TRUE(dut) << ok << "\n" << (dut ? "" : dut.error().ToString());
  }
}

}  // namespace
}  // namespace dismantle
