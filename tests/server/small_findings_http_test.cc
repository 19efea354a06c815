// End-to-end, the smaller findings of the hardening review (issue 15, item 10), each against
// the real server. Before: `--load` read any path a scene file named (absolute, "../",
// symbolic links) and one scene file whose name was a number stopped the server from
// starting; control characters of a request's path went raw into the log; an inertia of 1e308
// on a 1 kg box was accepted; a cached graph could outlive its deleted scene.

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/http_client.h"
#include "tests/support/http_testing.h"
#include "tests/support/server_process.h"
#include "tests/support/sql_rows.h"

namespace dismantle {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Body;
using testing::Example;
using testing::HttpClient;
using testing::HttpReply;
using testing::ServerProcess;
using testing::Sql;
using testing::WaitForJob;

void Write(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

std::string MeshScene(const std::string& name, const std::string& file) {
  return json{
      {"name", name},
      {"bodies", {{{"id", 1}, {"shape", {{"type", "mesh"}, {"file", file}}}, {"density", 500}}}}}
      .dump();
}

TEST(SmallFindingsTest, LoadReadsMeshesOnlyFromTheSceneFilesFolder) {
  ServerProcess server;
  const fs::path root = fs::path(server.dir()) / "load";
  const fs::path scenes = root / "scenes";
  // Beside the folder, not in it (and not the same bytes as the cube inside: meshes are
  // stored by content).
  Write(root / "secret.obj", std::string(testing::kCubeObj) + "# secret\n");
  Write(scenes / "meshes" / "cube.obj", testing::kCubeObj);
  fs::create_symlink(root / "secret.obj", scenes / "link.obj");
  Write(scenes / "ok.json", MeshScene("inside", "meshes/cube.obj"));
  Write(scenes / "up.json", MeshScene("dot dot", "../secret.obj"));
  Write(scenes / "absolute.json", MeshScene("absolute", (root / "secret.obj").string()));
  Write(scenes / "link.json", MeshScene("symlink", "link.obj"));
  Write(scenes / "number.json", R"({"name": 5, "bodies": []})");
  std::vector<std::string> args;
  for (const char* f : {"up.json", "absolute.json", "link.json", "number.json", "ok.json"}) {
    args.push_back("--load");
    args.push_back((scenes / f).string());
  }
  ASSERT_TRUE(server.Start(args)) << server.log();
  HttpClient http(server.port());
  const json listed = Body(http.Get("/v1/scenes"));
  ASSERT_EQ(listed["items"].size(), 1u) << listed.dump();
  EXPECT_EQ(listed["items"][0]["name"], "inside");
  const std::string log = server.log();
  size_t outside = 0;
  for (size_t at = log.find("is outside the scene's folder"); at != std::string::npos;
       at = log.find("is outside the scene's folder", at + 1)) {
    ++outside;
  }
  EXPECT_EQ(outside, 3u) << log;
  EXPECT_NE(log.find("/name must be a string"), std::string::npos) << log;
  // Only the mesh inside the folder was uploaded.
  EXPECT_EQ(Sql(server.db_path(), "SELECT count(*) FROM meshes"), std::vector<std::string>{"1"});
}

// A folder the operator names with --load-mesh-root may hold meshes too (the CAD examples
// name theirs in ../shared/data); nothing beside it.
TEST(SmallFindingsTest, LoadReadsMeshesFromANamedMeshRoot) {
  ServerProcess server;
  const fs::path root = fs::path(server.dir()) / "load";
  Write(root / "data" / "part.obj", testing::kCubeObj);
  Write(root / "other.obj", std::string(testing::kCubeObj) + "# other\n");
  Write(root / "scenes" / "cad.json", MeshScene("cad", "../data/part.obj"));
  Write(root / "scenes" / "other.json", MeshScene("other", "../other.obj"));
  ASSERT_TRUE(server.Start({"--load", (root / "scenes" / "cad.json").string(), "--load",
                            (root / "scenes" / "other.json").string(), "--load-mesh-root",
                            (root / "data").string()}))
      << server.log();
  HttpClient http(server.port());
  const json listed = Body(http.Get("/v1/scenes"));
  ASSERT_EQ(listed["items"].size(), 1u) << listed.dump();
  EXPECT_EQ(listed["items"][0]["name"], "cad");
  EXPECT_NE(server.log().find("other.obj is outside"), std::string::npos) << server.log();
}

TEST(SmallFindingsTest, ControlCharactersOfAPathAreEscapedInTheLogAndCounted) {
  ServerProcess server;
  ASSERT_TRUE(server.Start({"--log-level", "info"})) << server.log();
  HttpClient http(server.port());
  const HttpReply newline = http.Get("/v1/scenes/a%0Afake%20log%20line");
  EXPECT_EQ(newline.status, 404);
  EXPECT_EQ(Body(newline)["title"], "Not found") << newline.body;
  const HttpReply escape = http.Get("/v1/%1B[31mred");
  EXPECT_EQ(escape.status, 404);
  const std::string metrics = http.Get("/metrics").body;
  EXPECT_NE(metrics.find(R"(route="/v1/scenes/{id}",status="404"} 1)"), std::string::npos)
      << metrics;
  EXPECT_NE(metrics.find(R"(route="unmatched",status="404"} 1)"), std::string::npos) << metrics;
  const std::string log = server.log();
  EXPECT_NE(log.find(R"(GET /v1/scenes/a\x0afake log line" 404)"), std::string::npos) << log;
  EXPECT_NE(log.find(R"(GET /v1/\x1b[31mred" 404)"), std::string::npos) << log;
  EXPECT_EQ(log.find('\x1b'), std::string::npos) << "a raw escape reached the log";
  EXPECT_EQ(log.find("\nfake log line"), std::string::npos) << "a forged log line";
}

TEST(SmallFindingsTest, AnInertiaNoBodyOfItsShapeCanHaveIsRefused) {
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port());
  auto box = [](double moment) {
    return json{{"name", "heavy spin"},
                {"bodies",
                 {{{"id", 1},
                   {"shape", {{"type", "box"}, {"size", {0.1, 0.1, 0.1}}}},
                   {"mass", 1.0},
                   {"inertia", {moment, moment, moment, 0, 0, 0}}}}}}
        .dump();
  };
  const HttpReply huge = http.Post("/v1/scenes", box(1e308));
  EXPECT_EQ(huge.status, 422) << huge.body;
  ASSERT_TRUE(Body(huge)["errors"].is_array()) << huge.body;
  EXPECT_EQ(Body(huge)["errors"][0]["pointer"], "/bodies/0/inertia") << huge.body;
  // A box's own inertia (m (a^2 + a^2) / 12) is accepted.
  EXPECT_EQ(http.Post("/v1/scenes", box(2.0 * 0.01 / 12.0)).status, 201);
  EXPECT_EQ(Body(http.Get("/v1/scenes"))["items"].size(), 1u);
}

TEST(SmallFindingsTest, AGraphGoesWithItsScene) {
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port(), 30.0);
  const HttpReply scene = http.Post("/v1/scenes", Example("tower.json"));
  ASSERT_EQ(scene.status, 201) << scene.body;
  const std::string id = Body(scene)["id"];
  const HttpReply plan = http.Post("/v1/scenes/" + id + "/plans", "{}");
  ASSERT_EQ(plan.status, 202) << plan.body;
  const json job = WaitForJob(http, Body(plan)["id"], 60.0);
  ASSERT_EQ(job["state"], "succeeded") << job.dump();
  const std::string graph = "/v1/graphs/" + job["graph"].get<std::string>();
  // Read, so that the server holds it in memory.
  ASSERT_EQ(http.Get(graph).status, 200);
  ASSERT_EQ(http.Get(graph + "/nodes").status, 200);
  ASSERT_EQ(http.Request("DELETE", "/v1/scenes/" + id).status, 204);
  EXPECT_EQ(http.Get(graph).status, 404);
  EXPECT_EQ(http.Get(graph + "/nodes").status, 404);
  EXPECT_EQ(http.Post(graph + "/queries", R"({"type": "extract", "bodies": [1]})").status, 404);
}

}  // namespace
}  // namespace dismantle
