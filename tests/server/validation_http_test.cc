// End-to-end, the scene validation table (reliability.md T6) through the real server: every
// invalid scene of testing::BadSceneTable() POSTed to /v1/scenes is refused with the pointer of
// its first violation, and nothing stored before is lost or changed.

#include <map>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/bad_scenes.h"
#include "tests/support/engines.h"
#include "tests/support/http_client.h"
#include "tests/support/http_testing.h"
#include "tests/support/server_process.h"

namespace dismantle {
namespace {

using nlohmann::json;
using testing::Body;
using ::testing::HasSubstr;
using testing::HttpClient;
using testing::HttpReply;
using testing::kCubeObj;
using testing::kOpenCubeObj;
using testing::ServerProcess;

// Replaces every `"from"` (a quoted JSON string) by `"to"`.
std::string ReplaceQuoted(std::string text, const std::string& from, const std::string& to) {
  const std::string a = "\"" + from + "\"", b = "\"" + to + "\"";
  for (size_t at = text.find(a); at != std::string::npos; at = text.find(a, at + b.size()))
    text.replace(at, a.size(), b);
  return text;
}

// The cases whose body is not a JSON document the server can read at all: the server answers
// 400 bad-request for them (docs/http-api.md: malformed JSON, deeper than 64 levels), without an
// `errors` list; every other case is 422 with the pointer.
bool IsNotAJsonDocument(const std::string& what) {
  return what == std::string("syntax error") || what == std::string("nesting deeper than 64") ||
         std::string(what).rfind("number overflow", 0) == 0;
}

// Every case of the table is refused with its pointer; a scene stored before is intact after.
// On either store: a refused scene leaves nothing half-written in either.
class ValidationHttpTest : public testing::EngineTest {};
DISMANTLE_ON_EACH_ENGINE(ValidationHttpTest);

TEST_P(ValidationHttpTest, EveryBadSceneIsRefusedByPointerAndNothingStoredIsLost) {
  ServerProcess server;
  ASSERT_NO_FATAL_FAILURE(UseEngine(server));
  ASSERT_TRUE(server.Start({"--workers", "1"})) << server.log();
  HttpClient http(server.port());

  std::map<std::string, std::string> ids;
  for (const auto& [name, obj] : {std::pair<std::string, const char*>{"cube", kCubeObj},
                                  std::pair<std::string, const char*>{"open", kOpenCubeObj}}) {
    const HttpReply up = http.Post("/v1/meshes?format=obj", obj, {"Content-Type: model/obj"});
    ASSERT_EQ(up.status, 201) << up.body;
    ids[name] = Body(up)["id"];
    EXPECT_EQ(Body(up)["watertight"].get<bool>(), name == "cube") << up.body;
  }
  auto resolve = [&](const std::string& text) {
    return ReplaceQuoted(ReplaceQuoted(text, "cube", ids["cube"]), "open", ids["open"]);
  };

  // The baselines are valid: each case fails for its own reason, not a broken block.
  for (const std::string& base : testing::BadSceneBaselines()) {
    SCOPED_TRACE(base.substr(0, 200));
    const HttpReply ok = http.Post("/v1/scenes", resolve(base));
    ASSERT_EQ(ok.status, 201) << ok.body;
    ASSERT_EQ(http.Request("DELETE", "/v1/scenes/" + Body(ok)["id"].get<std::string>()).status,
              204);
  }
  // Deleting a scene deleted the meshes no other scene names: upload them again.
  for (const auto& [name, obj] : {std::pair<std::string, const char*>{"cube", kCubeObj},
                                  std::pair<std::string, const char*>{"open", kOpenCubeObj}}) {
    EXPECT_EQ(http.Get("/v1/meshes/" + ids[name]).status, 404) << name;
    const HttpReply up = http.Post("/v1/meshes?format=obj", obj, {"Content-Type: model/obj"});
    ASSERT_EQ(up.status, 201) << up.body;
    EXPECT_EQ(Body(up)["id"], ids[name]);
  }

  // One valid scene stored before the table.
  const std::string kept_text = resolve(
      R"({"name": "kept", "bodies": [{"id": 1, "shape": {"type": "mesh", "mesh": "cube"}},
          {"id": 2, "shape": {"type": "box", "size": [0.1, 0.1, 0.1]},
           "pose": {"position": [0, 0, 0.15]}}], "demonstrations": [[1, 2]]})");
  const HttpReply kept = http.Post("/v1/scenes", kept_text);
  ASSERT_EQ(kept.status, 201) << kept.body;
  const json kept_scene = Body(kept);
  const std::string kept_id = kept_scene["id"];

  const auto table = testing::BadSceneTable();
  ASSERT_GE(table.size(), 40u);
  int bad_requests = 0, invalid = 0;
  for (const testing::BadScene& c : table) {
    SCOPED_TRACE(c.what);
    const HttpReply r = http.Post("/v1/scenes", resolve(c.json));
    EXPECT_EQ(r.Header("Content-Type"), "application/problem+json") << r.body;
    EXPECT_EQ(r.headers.count("exception_what"), 0u);
    const json problem = Body(r);
    ASSERT_TRUE(problem.is_object()) << r.body;
    if (IsNotAJsonDocument(c.what)) {
      ++bad_requests;
      EXPECT_EQ(r.status, 400) << r.body;
      EXPECT_EQ(problem.value("type", ""), "urn:dismantle:problem:bad-request") << r.body;
      EXPECT_FALSE(problem.contains("errors")) << r.body;
      EXPECT_FALSE(problem.value("detail", "").empty()) << r.body;
      continue;
    }
    ++invalid;
    EXPECT_EQ(r.status, 422) << r.body;
    EXPECT_EQ(problem.value("type", ""), "urn:dismantle:problem:invalid-input") << r.body;
    ASSERT_TRUE(problem.contains("errors") && !problem["errors"].empty()) << r.body;
    EXPECT_EQ(problem["errors"][0].value("pointer", "?"), c.pointer) << r.body;
    EXPECT_FALSE(problem["errors"][0].value("detail", "").empty()) << r.body;
  }
  EXPECT_EQ(bad_requests, 5);
  EXPECT_EQ(invalid + bad_requests, static_cast<int>(table.size()));

  // Only the kept scene is listed, and it is unchanged, demonstrations included.
  const json list = Body(http.Get("/v1/scenes?page_size=1000"));
  ASSERT_TRUE(list.contains("items")) << list.dump();
  ASSERT_EQ(list["items"].size(), 1u) << list.dump();
  EXPECT_EQ(list["items"][0]["id"], kept_id);
  EXPECT_EQ(list["items"][0]["bodies"], 2);
  EXPECT_EQ(Body(http.Get("/v1/scenes/" + kept_id)), kept_scene);
  const json demos = Body(http.Get("/v1/scenes/" + kept_id + "/demonstrations"));
  ASSERT_EQ(demos["items"].size(), 1u) << demos.dump();
  EXPECT_EQ(demos["items"][0]["order"], json::array({1, 2}));
  EXPECT_EQ(http.Get("/v1/meshes/" + ids["cube"] + "/data").body, kCubeObj);
  EXPECT_EQ(http.Get("/healthz").status, 200);
}

}  // namespace
}  // namespace dismantle
