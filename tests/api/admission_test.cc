// Admission of requests: Host, Origin on writes, bearer tokens and their scopes, media types.

#include "api/admission.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "api/tokens.h"

namespace dismantle::api {
namespace {

using Headers = std::multimap<std::string, std::string>;

int StatusOf(const AdmissionVerdict& v) {
  return v.refusal ? v.refusal->status : 0;
}

TEST(TokensTest, AParsedFileFindsItsTokensByHashOnly) {
  const std::string read = NewToken(), write = NewToken();
  EXPECT_EQ(read.size(), 4u + 43u);
  EXPECT_NE(read, write);
  const std::string text = "# tokens\n\n" + TokenLine(read, TokenScope::kRead, "viewer") +
                           TokenLine(write, TokenScope::kWrite, "ci");
  EXPECT_EQ(text.find(read), std::string::npos) << "a token is kept as its hash only";
  auto set = TokenSet::Parse(text);
  ASSERT_TRUE(set) << set.error().ToString();
  ASSERT_EQ(set->entries().size(), 2u);
  ASSERT_TRUE(set->Find(read));
  EXPECT_EQ(set->Find(read)->name, "viewer");
  EXPECT_EQ(set->Find(read)->scope, TokenScope::kRead);
  EXPECT_EQ(set->Find(write)->scope, TokenScope::kWrite);
  EXPECT_FALSE(set->Find(read + "x"));
  EXPECT_FALSE(set->Find(""));
}

TEST(TokensTest, ABadLineIsNamed) {
  const std::string ok = TokenLine(NewToken(), TokenScope::kRead, "a");
  for (const std::string& bad :
       {std::string("sha256:abc read a\n"), "md5:" + std::string(64, 'a') + " read a\n",
        "sha256:" + std::string(64, 'a') + " admin a\n",
        "sha256:" + std::string(64, 'a') + " read\n",
        "sha256:" + std::string(64, 'a') + " read two words\n"}) {
    auto set = TokenSet::Parse("# first\n" + bad);
    ASSERT_FALSE(set) << bad;
    EXPECT_NE(set.error().message.find("line 2"), std::string::npos) << set.error().message;
  }
  // A name given twice is named at its second line.
  auto twice = TokenSet::Parse("# first\n" + ok + ok);
  ASSERT_FALSE(twice);
  EXPECT_NE(twice.error().message.find("line 3"), std::string::npos) << twice.error().message;
}

TEST(TokensTest, AddTokenAppendsAPrivateFile) {
  const std::string path = ::testing::TempDir() + "tokens-" + std::to_string(getpid());
  std::filesystem::remove(path);
  auto first = AddToken(path, TokenScope::kWrite, "admin");
  ASSERT_TRUE(first) << first.error().ToString();
  auto second = AddToken(path, TokenScope::kRead, "viewer");
  ASSERT_TRUE(second);
  EXPECT_FALSE(AddToken(path, TokenScope::kRead, "viewer")) << "a name is taken once";
  EXPECT_FALSE(AddToken(path, TokenScope::kRead, "two words"));
  const auto perms = std::filesystem::status(path).permissions();
  EXPECT_EQ(perms & std::filesystem::perms::group_all, std::filesystem::perms::none);
  EXPECT_EQ(perms & std::filesystem::perms::others_all, std::filesystem::perms::none);
  auto set = TokenSet::Load(path);
  ASSERT_TRUE(set);
  EXPECT_EQ(set->Find(*first)->name, "admin");
  EXPECT_EQ(set->Find(*second)->name, "viewer");
  std::filesystem::remove(path);
}

TEST(AdmissionTest, ServedHostsOfABind) {
  EXPECT_EQ(ServedHosts("127.0.0.1", {}),
            (std::vector<std::string>{"localhost", "127.0.0.1", "::1", "127.0.0.1"}));
  EXPECT_TRUE(ServedHosts("0.0.0.0", {}).empty()) << "a wildcard bind serves any name";
  EXPECT_EQ(ServedHosts("0.0.0.0", {"Planner.Example.org"}).back(), "planner.example.org");
  EXPECT_TRUE(IsLoopbackHost("127.0.0.1"));
  EXPECT_TRUE(IsLoopbackHost("::1"));
  EXPECT_TRUE(IsLoopbackHost("localhost"));
  EXPECT_FALSE(IsLoopbackHost("0.0.0.0"));
  EXPECT_FALSE(IsLoopbackHost("192.168.1.4"));
}

TEST(AdmissionTest, HostsOtherThanTheServedOnesAreMisdirected) {
  const Admission a({ServedHosts("127.0.0.1", {}), {}});
  auto check = [&](const std::string& host) {
    return StatusOf(a.Check("GET", "/v1/scenes", {{"host", host}}, "127.0.0.1", false));
  };
  EXPECT_EQ(check("127.0.0.1:8080"), 0);
  EXPECT_EQ(check("localhost:8080"), 0);
  EXPECT_EQ(check("LOCALHOST"), 0);
  EXPECT_EQ(check("[::1]:8080"), 0);
  EXPECT_EQ(check("attacker.example:8080"), 421) << "DNS rebinding";
  EXPECT_EQ(check("127.0.0.1.attacker.example"), 421);
  const auto v = a.Check("GET", "/", {{"host", "evil.example"}}, "127.0.0.1", false);
  ASSERT_TRUE(v.refusal);
  EXPECT_NE(v.refusal->body.find("--allowed-host evil.example"), std::string::npos);
}

TEST(AdmissionTest, WritesFromAnotherOriginAreRefused) {
  const Admission a({ServedHosts("127.0.0.1", {}), {}});
  const Headers same = {{"host", "127.0.0.1:8080"}, {"origin", "http://127.0.0.1:8080"}};
  const Headers other = {{"host", "127.0.0.1:8080"}, {"origin", "https://evil.example"}};
  const Headers port = {{"host", "127.0.0.1:8080"}, {"origin", "http://127.0.0.1:9999"}};
  const Headers null_origin = {{"host", "127.0.0.1:8080"}, {"origin", "null"}};
  EXPECT_EQ(StatusOf(a.Check("DELETE", "/v1/scenes/x", same, "127.0.0.1", false)), 0);
  EXPECT_EQ(StatusOf(a.Check("DELETE", "/v1/scenes/x", other, "127.0.0.1", false)), 403);
  EXPECT_EQ(StatusOf(a.Check("POST", "/v1/jobs/x:cancel", port, "127.0.0.1", false)), 403);
  EXPECT_EQ(StatusOf(a.Check("POST", "/v1/jobs/x:cancel", null_origin, "127.0.0.1", false)), 403);
  // Reads are the browser's to protect (no CORS headers are sent).
  EXPECT_EQ(StatusOf(a.Check("GET", "/v1/scenes", other, "127.0.0.1", false)), 0);
  // No Origin: not a browser's cross-site request (curl, services).
  EXPECT_EQ(StatusOf(a.Check("DELETE", "/v1/scenes/x", {{"host", "127.0.0.1"}}, "1.2.3.4", false)),
            0);
}

TEST(AdmissionTest, BodiesNeedTheirMediaType) {
  const Admission a({{}, {}});
  auto check = [&](const std::string& path, const std::string& type) {
    Headers h;
    if (!type.empty()) h.emplace("content-type", type);
    return StatusOf(a.Check("POST", path, h, "127.0.0.1", true));
  };
  EXPECT_EQ(check("/v1/scenes", "application/json"), 0);
  EXPECT_EQ(check("/v1/scenes", "Application/JSON; charset=utf-8"), 0);
  EXPECT_EQ(check("/v1/scenes", "text/plain"), 415) << "an HTML form can send text/plain";
  EXPECT_EQ(check("/v1/scenes", "application/x-www-form-urlencoded"), 415);
  EXPECT_EQ(check("/v1/scenes", "multipart/form-data; boundary=x"), 415);
  EXPECT_EQ(check("/v1/scenes", ""), 415);
  EXPECT_EQ(check("/v1/meshes", "model/obj"), 0);
  EXPECT_EQ(check("/v1/meshes", "model/stl"), 0);
  EXPECT_EQ(check("/v1/meshes", "application/octet-stream"), 0);
  EXPECT_EQ(check("/v1/meshes", "text/plain"), 415);
  // No body, nothing to check.
  EXPECT_EQ(StatusOf(a.Check("POST", "/v1/jobs/x:cancel", {}, "127.0.0.1", false)), 0);
  const auto v = a.Check("POST", "/v1/scenes", {{"content-type", "text/plain"}}, "h", true);
  EXPECT_NE(v.refusal->body.find("Content-Type: application/json"), std::string::npos);
}

TEST(AdmissionTest, TokensAndScopes) {
  const std::string read = NewToken(), write = NewToken();
  auto tokens = TokenSet::Parse(TokenLine(read, TokenScope::kRead, "viewer") +
                                TokenLine(write, TokenScope::kWrite, "ci"));
  ASSERT_TRUE(tokens);
  const Admission a({{}, *tokens});
  EXPECT_TRUE(a.requires_token());
  auto check = [&](const std::string& method, const std::string& path, const std::string& auth) {
    Headers h;
    if (!auth.empty()) h.emplace("authorization", auth);
    return a.Check(method, path, h, "10.0.0.7", false);
  };
  const auto none = check("GET", "/v1/scenes", "");
  EXPECT_EQ(StatusOf(none), 401);
  bool challenged = false;
  for (const auto& [k, v] : none.refusal->headers)
    challenged = challenged || (k == "WWW-Authenticate" && v.rfind("Bearer", 0) == 0);
  EXPECT_TRUE(challenged);
  EXPECT_EQ(StatusOf(check("GET", "/v1/scenes", "Basic dXNlcjpwYXNz")), 401);
  EXPECT_EQ(StatusOf(check("GET", "/v1/scenes", "Bearer dsm_wrong")), 401);
  EXPECT_EQ(StatusOf(check("GET", "/v1/scenes", "Bearer " + read)), 0);
  EXPECT_EQ(StatusOf(check("GET", "/v1/scenes", "bearer  " + read)), 0);
  EXPECT_EQ(StatusOf(check("POST", "/v1/scenes", "Bearer " + read)), 403);
  EXPECT_EQ(StatusOf(check("DELETE", "/v1/scenes/x", "Bearer " + read)), 403);
  // A graph query stores nothing: a read token may ask it, but nothing else under the graph.
  EXPECT_EQ(StatusOf(check("POST", "/v1/graphs/g1/queries", "Bearer " + read)), 0);
  EXPECT_EQ(StatusOf(check("POST", "/v1/graphs/g1/motions", "Bearer " + read)), 403);
  EXPECT_EQ(StatusOf(check("POST", "/v1/graphs/g1/x/queries", "Bearer " + read)), 403);
  EXPECT_EQ(StatusOf(check("POST", "/v1/graphs//queries", "Bearer " + read)), 403);
  EXPECT_EQ(StatusOf(check("POST", "/v1/scenes", "Bearer " + write)), 0);
  EXPECT_EQ(check("POST", "/v1/scenes", "Bearer " + write).principal, "token:ci");
  EXPECT_EQ(check("GET", "/v1/scenes", "Bearer " + read).principal, "token:viewer");
  // The viewer's files and the probes need none.
  for (const char* path :
       {"/", "/assets/app.js", "/vendor/three.module.js", "/healthz", "/readyz", "/openapi.json"}) {
    EXPECT_EQ(StatusOf(check("GET", path, "")), 0) << path;
  }
  EXPECT_EQ(StatusOf(check("GET", "/metrics", "")), 401);
  // Without tokens the principal is the address.
  const Admission open({{}, {}});
  EXPECT_EQ(open.Check("GET", "/v1/scenes", {}, "10.0.0.7", false).principal, "addr:10.0.0.7");
}

}  // namespace
}  // namespace dismantle::api
