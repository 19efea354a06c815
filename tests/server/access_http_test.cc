// End-to-end: who may use the server. Before, anything that could reach the port could: a web
// page in the user's browser could POST scenes and DELETE every scene (cross-site requests,
// DNS rebinding), Content-Type was ignored, and the server bound any address without tokens.
// Now writes from another Origin are refused, Host must be a served name, bodies need their
// media type, and a server bound beyond loopback requires bearer tokens with scopes.

#include <filesystem>
#include <string>
#include <vector>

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
using testing::HttpClient;
using testing::HttpReply;
using testing::ReadText;
using testing::ServerProcess;

constexpr const char* kJson = "Content-Type: application/json";

size_t SceneCount(HttpClient& http, const std::vector<std::string>& auth = {}) {
  return Body(http.Request("GET", "/v1/scenes", "", auth))["items"].size();
}

TEST(AccessTest, ACrossSitePageCannotWriteOrDelete) {
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port());
  const HttpReply created = http.Post("/v1/scenes", Example("tower.json"));
  ASSERT_EQ(created.status, 201) << created.body;
  const std::string id = Body(created)["id"];
  const std::string evil = "Origin: https://evil.example";

  // What a page on evil.example can make the user's browser send without asking first.
  const HttpReply form_post =
      http.Request("POST", "/v1/scenes", Example("tower.json"), {"Content-Type: text/plain", evil});
  EXPECT_EQ(form_post.status, 403) << form_post.body;
  const HttpReply del = http.Request("DELETE", "/v1/scenes/" + id, "", {evil});
  EXPECT_EQ(del.status, 403) << del.body;
  EXPECT_EQ(Body(del)["type"], "urn:dismantle:problem:cross-origin");
  const HttpReply cancel = http.Request("POST", "/v1/jobs/none:cancel", "", {"Origin: null"});
  EXPECT_EQ(cancel.status, 403);
  EXPECT_EQ(SceneCount(http), 1u) << "nothing was stored or deleted";
  EXPECT_EQ(http.Get("/v1/scenes/" + id).status, 200);

  // DNS rebinding: evil.example resolving to 127.0.0.1 sends its own name as Host.
  const HttpReply rebound =
      http.Raw("GET /v1/scenes HTTP/1.1\r\nHost: evil.example:" + std::to_string(server.port()) +
               "\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(rebound.status, 421) << rebound.body;
  EXPECT_EQ(Body(rebound)["type"], "urn:dismantle:problem:misdirected-request");

  // The viewer itself (same origin, as a browser sends it: Host with the port) writes as before.
  const std::string authority = "127.0.0.1:" + std::to_string(server.port());
  const std::string body = Example("six_stacks.json");
  const HttpReply own_post =
      http.Raw("POST /v1/scenes HTTP/1.1\r\nHost: " + authority + "\r\nOrigin: http://" +
               authority + "\r\n" + kJson + "\r\nContent-Length: " + std::to_string(body.size()) +
               "\r\nConnection: close\r\n\r\n" + body);
  EXPECT_EQ(own_post.status, 201) << own_post.body;
  const HttpReply own_delete =
      http.Raw("DELETE /v1/scenes/" + id + " HTTP/1.1\r\nHost: " + authority +
               "\r\nOrigin: http://" + authority + "\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(own_delete.status, 204) << own_delete.body;
  // The same origin on another port is another site.
  const HttpReply other_port =
      http.Raw("DELETE /v1/scenes/" + Body(own_post)["id"].get<std::string>() +
               " HTTP/1.1\r\nHost: " + authority +
               "\r\nOrigin: http://127.0.0.1:1\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(other_port.status, 403) << other_port.body;
}

TEST(AccessTest, BodiesNeedTheirMediaType) {
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port());
  for (const char* type :
       {"text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x"}) {
    const HttpReply r = http.Request("POST", "/v1/scenes", Example("tower.json"),
                                     {std::string("Content-Type: ") + type});
    EXPECT_EQ(r.status, 415) << type;
    EXPECT_NE(Body(r)["detail"].get<std::string>().find("Content-Type: application/json"),
              std::string::npos);
  }
  const HttpReply none = http.Request("POST", "/v1/scenes", Example("tower.json"), {});
  EXPECT_EQ(none.status, 415);
  EXPECT_EQ(SceneCount(http), 0u);
  EXPECT_EQ(
      http.Request("POST", "/v1/meshes", testing::kCubeObj, {"Content-Type: text/plain"}).status,
      415);
  EXPECT_EQ(
      http.Request("POST", "/v1/meshes", testing::kCubeObj, {"Content-Type: model/obj"}).status,
      201);
  EXPECT_EQ(http.Post("/v1/scenes", Example("tower.json")).status, 201);
}

TEST(AccessTest, ABindBeyondLoopbackNeedsTokens) {
  ServerProcess server;
  EXPECT_FALSE(server.Start({"--host", "0.0.0.0"}));
  EXPECT_NE(server.log().find("needs API tokens"), std::string::npos) << server.log();
}

TEST(AccessTest, TokensAndScopes) {
  ServerProcess server;
  const std::string file = server.dir() + "/tokens";
  // A missing file is created with one write token, printed once; only its hash is kept.
  ASSERT_TRUE(server.Start({"--host", "0.0.0.0", "--auth-token-file", file})) << server.log();
  const std::string log = server.log();
  const size_t at = log.find("dsm_");
  ASSERT_NE(at, std::string::npos) << log;
  const std::string admin = log.substr(at, 47);
  EXPECT_EQ(ReadText(file).find(admin), std::string::npos);
  EXPECT_NE(ReadText(file).find(" write admin"), std::string::npos);

  std::string err;
  ASSERT_EQ(
      server.RunOnce({"token", "create", "--file", file, "--name", "viewer", "--scope", "read"},
                     30.0, &err),
      0)
      << err;
  const std::string printed = ReadText(server.dir() + "/once.stdout");
  const std::string reader = printed.substr(0, printed.find('\n'));
  ASSERT_EQ(reader.rfind("dsm_", 0), 0u) << printed;
  // Tokens are read at start.
  ASSERT_EQ(server.Stop(), 0);
  ASSERT_TRUE(server.Start({"--host", "0.0.0.0", "--auth-token-file", file})) << server.log();

  HttpClient http(server.port());
  const HttpReply anonymous = http.Get("/v1/scenes");
  EXPECT_EQ(anonymous.status, 401);
  EXPECT_EQ(anonymous.Header("www-authenticate").rfind("Bearer", 0), 0u);
  EXPECT_EQ(http.Request("GET", "/v1/scenes", "", {"Authorization: Bearer dsm_forged"}).status,
            401);
  const std::string as_reader = "Authorization: Bearer " + reader;
  const std::string as_admin = "Authorization: Bearer " + admin;
  EXPECT_EQ(http.Request("GET", "/v1/scenes", "", {as_reader}).status, 200);
  const HttpReply read_write =
      http.Request("POST", "/v1/scenes", Example("tower.json"), {kJson, as_reader});
  EXPECT_EQ(read_write.status, 403);
  EXPECT_NE(read_write.body.find("read scope"), std::string::npos);
  const HttpReply written =
      http.Request("POST", "/v1/scenes", Example("tower.json"), {kJson, as_admin});
  ASSERT_EQ(written.status, 201) << written.body;
  EXPECT_EQ(SceneCount(http, {as_reader}), 1u);
  // An unauthenticated request is refused before its body is read: a big one costs nothing.
  EXPECT_EQ(http.Request("POST", "/v1/scenes", std::string(4 << 20, ' '), {kJson}).status, 401);
  // The page, its files and the probes need no token; the viewer asks for one when refused.
  EXPECT_EQ(http.Get("/healthz").status, 200);
  EXPECT_EQ(http.Get("/readyz").status, 200);
  EXPECT_EQ(http.Get("/").status, 200);
  EXPECT_EQ(http.Get("/openapi.json").status, 200);
  EXPECT_EQ(http.Get("/metrics").status, 401);
}

TEST(AccessTest, ABadTokenFileStopsTheStart) {
  ServerProcess server;
  const std::string file = server.dir() + "/tokens";
  {
    std::FILE* f = std::fopen(file.c_str(), "w");
    std::fputs("sha256:1234 write admin\n", f);
    std::fclose(f);
  }
  EXPECT_FALSE(server.Start({"--auth-token-file", file}));
  EXPECT_NE(server.log().find("line 1"), std::string::npos) << server.log();
}

}  // namespace
}  // namespace dismantle
