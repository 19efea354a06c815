// End-to-end: the real `dismantle serve` serves the viewer from the source tree (web/ and the
// npm packages in node_modules/), the contact graph the viewer draws, and keeps serving the API
// when the viewer's files are not there.

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/http_client.h"
#include "tests/support/http_testing.h"
#include "tests/support/server_process.h"

namespace dismantle {
namespace {

using nlohmann::json;
using testing::Body;
using testing::Example;
using ::testing::HasSubstr;
using testing::HttpClient;
using testing::HttpReply;
using testing::ServerProcess;

class ViewerHttpTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // The defaults under test are the source tree's: no folder from the caller's environment.
    ::unsetenv("DISMANTLE_WEB_ROOT");
    ::unsetenv("DISMANTLE_VENDOR_ROOT");
  }
};

// With the default roots, `/` is the viewer's page and its files and libraries are served.
TEST_F(ViewerHttpTest, ServesTheViewerFromTheSourceTree) {
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port());

  HttpReply r = http.Get("/");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.Header("content-type"), "text/html; charset=utf-8");
  EXPECT_THAT(r.body, HasSubstr("Dismantle"));
  EXPECT_EQ(r.Header("x-content-type-options"), "nosniff");
  EXPECT_EQ(r.Header("cache-control"), "no-cache");
  const std::string etag = r.Header("etag");
  ASSERT_FALSE(etag.empty());
  r = http.Request("GET", "/", "", {"If-None-Match: " + etag});
  EXPECT_EQ(r.status, 304);
  EXPECT_EQ(r.Header("etag"), etag);

  r = http.Get("/assets/app.js");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.Header("content-type"), "text/javascript; charset=utf-8");

  r = http.Get("/vendor/three.module.js");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.Header("content-type"), "text/javascript; charset=utf-8");
  EXPECT_EQ(r.Header("cache-control"), "public, max-age=86400");
  EXPECT_THAT(r.body, HasSubstr("three.core.js"));
  EXPECT_EQ(http.Get("/vendor/cytoscape.esm.min.mjs").status, 200);

  // Path tricks reach no file: not the source tree's README, not a hidden or unknown file.
  for (const std::string target :
       {"/assets/..%2FREADME.md", "/assets/%2e%2e", "/assets/../README.md", "/assets/README.md",
        "/assets/.hidden", "/vendor/..%2F..%2FREADME.md", "/vendor/three", "/assets/app.js/"}) {
    r = http.Get(target);
    EXPECT_EQ(r.status, 404) << target;
    EXPECT_EQ(r.Header("content-type"), "application/problem+json") << target;
  }
}

// The tower's contact graph: blocks 1-2-3 stacked, the can 4 apart; 1 and 4 on the ground.
TEST_F(ViewerHttpTest, ContactsOfTheTower) {
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port());
  HttpReply r = http.Post("/v1/scenes", Example("tower.json"));
  ASSERT_EQ(r.status, 201) << r.body;
  const std::string id = Body(r)["id"];

  r = http.Get("/v1/scenes/" + id + "/contacts");
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.Header("content-type"), "application/json");
  const json contacts = Body(r);
  EXPECT_EQ(contacts["scene"], id);
  ASSERT_EQ(contacts["pairs"].size(), 2u) << r.body;
  EXPECT_EQ(contacts["pairs"][0]["a"], 1);
  EXPECT_EQ(contacts["pairs"][0]["b"], 2);
  EXPECT_EQ(contacts["pairs"][1]["a"], 2);
  EXPECT_EQ(contacts["pairs"][1]["b"], 3);
  // The contacts are the faces at z = 0.1 and 0.2 m, within the tolerance (1e-4 m here).
  for (int i = 0; i < 2; ++i) {
    const json& pair = contacts["pairs"][i];
    EXPECT_LE(std::abs(pair["distance"].get<double>()), 1e-4) << pair;
    ASSERT_EQ(pair["point"].size(), 3u);
    EXPECT_NEAR(pair["point"][2].get<double>(), 0.1 * (i + 1), 1e-4) << pair;
    EXPECT_LE(std::abs(pair["point"][0].get<double>()), 0.05 + 1e-6) << pair;
    EXPECT_LE(std::abs(pair["point"][1].get<double>()), 0.05 + 1e-6) << pair;
  }
  EXPECT_EQ(contacts["on_ground"], json::parse("[1, 4]"));
  EXPECT_EQ(contacts["clusters"], json::parse("[[1, 2, 3], [4]]"));

  // The contract's example is this answer.
  std::ifstream in(std::string(DISMANTLE_SOURCE_DIR) + "/api/openapi.json");
  std::ostringstream text;
  text << in.rdbuf();
  const json example =
      json::parse(text.str())["paths"]["/v1/scenes/{id}/contacts"]["get"]["responses"]["200"]
                             ["content"]["application/json"]["example"];
  EXPECT_EQ(example["on_ground"], contacts["on_ground"]);
  EXPECT_EQ(example["clusters"], contacts["clusters"]);
  ASSERT_EQ(example["pairs"].size(), contacts["pairs"].size());
  for (size_t i = 0; i < example["pairs"].size(); ++i) {
    EXPECT_EQ(example["pairs"][i]["a"], contacts["pairs"][i]["a"]);
    EXPECT_EQ(example["pairs"][i]["b"], contacts["pairs"][i]["b"]);
  }

  // Immutable: the tag is the scene's, and it revalidates to 304.
  const std::string etag = r.Header("etag");
  EXPECT_EQ(etag, "\"contacts-" + id + "\"");
  r = http.Request("GET", "/v1/scenes/" + id + "/contacts", "", {"If-None-Match: " + etag});
  EXPECT_EQ(r.status, 304);
  EXPECT_EQ(r.body, "");
  EXPECT_EQ(r.Header("etag"), etag);
  r = http.Request("GET", "/v1/scenes/" + id + "/contacts", "", {"If-None-Match: \"other\""});
  EXPECT_EQ(r.status, 200);

  // An unknown scene is 404, also with a tag that would have matched.
  const std::string unknown = "3f2a9c0e5b7d41e6a8c9d0b1e2f3a4b5";
  r = http.Get("/v1/scenes/" + unknown + "/contacts");
  EXPECT_EQ(r.status, 404);
  EXPECT_EQ(r.Header("content-type"), "application/problem+json");
  EXPECT_EQ(Body(r)["type"], "urn:dismantle:problem:not-found");
  r = http.Request("GET", "/v1/scenes/" + unknown + "/contacts", "",
                   {"If-None-Match: \"contacts-" + unknown + "\""});
  EXPECT_EQ(r.status, 404);
}

// A web root that does not exist: the API works, `/` is 503 viewer-unavailable naming it.
TEST_F(ViewerHttpTest, MissingWebRootLeavesTheApiServing) {
  ServerProcess server;
  ASSERT_TRUE(server.Start({"--web-root", "/nonexistent"})) << server.log();
  HttpClient http(server.port());
  EXPECT_EQ(http.Get("/healthz").status, 200);
  HttpReply r = http.Post("/v1/scenes", Example("tower.json"));
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(http.Get("/v1/scenes/" + Body(r)["id"].get<std::string>() + "/contacts").status, 200);

  r = http.Get("/");
  EXPECT_EQ(r.status, 503);
  EXPECT_EQ(r.Header("content-type"), "application/problem+json");
  const json problem = Body(r);
  EXPECT_EQ(problem["type"], "urn:dismantle:problem:viewer-unavailable");
  EXPECT_EQ(problem["status"], 503);
  EXPECT_THAT(problem["detail"].get<std::string>(), HasSubstr("/nonexistent/index.html"));
  EXPECT_EQ(http.Get("/assets/app.js").status, 404);
  EXPECT_THAT(server.log(), HasSubstr("viewer unavailable"));
}

}  // namespace
}  // namespace dismantle
