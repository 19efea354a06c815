// End-to-end, hostile HTTP (reliability.md T3) against the real `dismantle serve` on port 0:
// bodies the guards refuse before reading them, JSON that must not reach the handlers,
// unknown routes and methods, path traversal, oversized request lines, header spoofing, floods
// of bad requests and a burst of simultaneous connects. Every refusal is a problem+json naming
// the problem, no exception text travels in a header, and the server keeps serving. On both
// stores: the guards sit in front of the store, and what they let through reaches it.

#include <atomic>
#include <chrono>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/engines.h"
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
using ::testing::Not;
using testing::SecondsSince;
using testing::ServerProcess;

using Clock = std::chrono::steady_clock;

// No header carries exception text (httplib without an exception handler sends EXCEPTION_WHAT).
void ExpectNoExceptionText(const HttpReply& r) {
  EXPECT_EQ(r.headers.count("exception_what"), 0u);
  for (const auto& [name, value] : r.headers) {
    EXPECT_THAT(value, Not(HasSubstr("exception"))) << name;
    EXPECT_THAT(value, Not(HasSubstr("what()"))) << name;
  }
}

// `r` is a problem+json with `status` and the slug `slug`.
void ExpectProblem(const HttpReply& r, int status, const std::string& slug) {
  EXPECT_EQ(r.status, status) << r.body;
  EXPECT_EQ(r.Header("Content-Type"), "application/problem+json") << r.body;
  const json problem = Body(r);
  ASSERT_TRUE(problem.is_object()) << r.body;
  EXPECT_EQ(problem.value("type", ""), "urn:dismantle:problem:" + slug) << r.body;
  EXPECT_EQ(problem.value("status", 0), status) << r.body;
  EXPECT_FALSE(problem.value("title", "").empty()) << r.body;
  ExpectNoExceptionText(r);
}

// A request with the given extra header lines and no body of its own.
std::string Head(const std::string& method, const std::string& target,
                 const std::vector<std::string>& headers) {
  std::string req = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  for (const std::string& h : headers)
    req += h + "\r\n";
  return req + "\r\n";
}

class HostileHttpTest : public testing::EngineTest {
 protected:
  void SetUp() override {
    UseEngine(server_);
    ASSERT_TRUE(server_.Start({"--workers", "1"})) << server_.log();
  }

  // The server still answers /healthz with 200 on a fresh connection.
  void ExpectHealthy() {
    HttpClient fresh(server_.port(), 5.0);
    const HttpReply r = fresh.Get("/healthz");
    EXPECT_EQ(r.status, 200) << "after the hostile request; log:\n" << server_.log();
    EXPECT_EQ(Body(r).value("status", ""), "ok");
  }

  ServerProcess server_;
};

// A Content-Length over the 8 MiB JSON limit is refused (413) before any of the body is sent.
TEST_P(HostileHttpTest, ContentLengthOverTheLimitIs413WithoutReadingTheBody) {
  HttpClient http(server_.port(), 5.0);
  const auto start = Clock::now();
  const HttpReply r = http.Raw(Head(
      "POST", "/v1/scenes",
      {"Content-Type: application/json", "Content-Length: " + std::to_string((8u << 20) + 1)}));
  ExpectProblem(r, 413, "payload-too-large");
  EXPECT_LT(SecondsSince(start), 2.0);
  // Mesh uploads have their own, larger limit; over it is 413 too.
  const HttpReply mesh =
      http.Raw(Head("POST", "/v1/meshes",
                    {"Content-Type: model/obj", "Content-Length: " + std::to_string(1u << 30)}));
  ExpectProblem(mesh, 413, "payload-too-large");
  // A Content-Length that is not a number.
  ExpectProblem(http.Raw(Head("POST", "/v1/scenes", {"Content-Length: 12abc"})), 400,
                "bad-request");
  ExpectHealthy();
}

// A chunked body is 411: 0.11.4 would read it past every limit.
TEST_P(HostileHttpTest, ChunkedBodyIs411) {
  HttpClient http(server_.port(), 5.0);
  const HttpReply r = http.Raw(
      Head("POST", "/v1/scenes", {"Content-Type: application/json", "Transfer-Encoding: chunked"}) +
      "2\r\n{}\r\n0\r\n\r\n");
  ExpectProblem(r, 411, "length-required");
  ExpectHealthy();
}

// A compressed body is 415: 0.11.4 would inflate a gzip bomb.
TEST_P(HostileHttpTest, CompressedBodyIs415) {
  HttpClient http(server_.port(), 5.0);
  const std::string junk = "\x1f\x8b\x08\x00\x00\x00\x00\x00\x00\x03";
  const HttpReply r = http.Raw(Head("POST", "/v1/scenes",
                                    {"Content-Type: application/json", "Content-Encoding: gzip",
                                     "Content-Length: " + std::to_string(junk.size())}) +
                               junk);
  ExpectProblem(r, 415, "unsupported-media-type");
  ExpectHealthy();
}

// A POST without Content-Length is 411 (and is not left waiting for a body).
TEST_P(HostileHttpTest, PostWithoutContentLengthIs411) {
  HttpClient http(server_.port(), 5.0);
  const auto start = Clock::now();
  const HttpReply r = http.Raw(Head("POST", "/v1/scenes", {"Content-Type: application/json"}));
  ExpectProblem(r, 411, "length-required");
  EXPECT_LT(SecondsSince(start), 2.0);
  ExpectHealthy();
}

// 100k-deep [[[...]]] is 400 at the parser (no stack overflow in dump or copy), and so are
// an overflowing number and malformed JSON; duplicate keys are a 422 naming the key.
TEST_P(HostileHttpTest, HostileJsonIsRefusedByPointerOrAsBadRequest) {
  HttpClient http(server_.port(), 10.0);
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  const HttpReply too_deep = http.Post("/v1/scenes", deep);
  ExpectProblem(too_deep, 400, "bad-request");
  EXPECT_THAT(Body(too_deep).value("detail", ""), HasSubstr("deeper than 64"));
  ExpectHealthy();

  const HttpReply overflow = http.Post("/v1/scenes", R"({"bodies":[1e400]})");
  ExpectProblem(overflow, 400, "bad-request");
  ExpectHealthy();

  for (const std::string& bad : {std::string(R"({"bodies": [)"), std::string("{'a': 1}"),
                                 std::string("nul"), std::string("{\"a\":\x01}")}) {
    SCOPED_TRACE(bad);
    ExpectProblem(http.Post("/v1/scenes", bad), 400, "bad-request");
  }
  // The same holds for the other JSON routes.
  ExpectProblem(http.Post("/v1/scenes/x/plans", "{"), 404, "not-found");  // scene first
  ExpectProblem(http.Post("/v1/graphs/x/queries", deep), 404, "not-found");
  ExpectHealthy();

  const HttpReply dup = http.Post("/v1/scenes", R"({"bodies": [], "bodies": []})");
  ExpectProblem(dup, 422, "invalid-input");
  const json problem = Body(dup);
  ASSERT_TRUE(problem.contains("errors")) << dup.body;
  EXPECT_EQ(problem["errors"][0]["pointer"], "/bodies");
  ExpectHealthy();
}

// Bytes that are not UTF-8 where the server echoes text (a path, a JSON syntax error, a key)
// are the client's fault: a 4xx problem, never a 500 from the problem document's dump().
TEST_P(HostileHttpTest, BytesThatAreNotUtf8AreAClientErrorNotA500) {
  HttpClient http(server_.port(), 5.0);
  auto expect_client_error = [&](const HttpReply& r) {
    EXPECT_GE(r.status, 400) << r.body;
    EXPECT_LT(r.status, 500) << r.body;
    EXPECT_EQ(r.Header("Content-Type"), "application/problem+json") << r.body;
    EXPECT_TRUE(Body(r).is_object()) << r.body;
    ExpectNoExceptionText(r);
  };
  // PostgreSQL's text refuses such bytes (and NUL), where SQLite stores them: the server
  // refuses them first, the same way on both stores.
  for (const char* target :
       {"/%ff", "/v1/meshes/%ff", "/v1/meshes/%ff/data", "/v1/scenes/%c3%28", "/v1/jobs/%ff",
        "/v1/graphs/%ff/nodes/0x1", "/v1/jobs/%ff/events", "/v1/scenes/a%00b", "/v1/jobs/%ed%a0%80",
        "/v1/jobs?scene=%ff", "/v1/jobs?scene=a%00"}) {
    SCOPED_TRACE(target);
    expect_client_error(http.Get(target));
  }
  EXPECT_EQ(http.Get("/v1/scenes/%ff").status, 404);
  EXPECT_EQ(http.Get("/v1/jobs?scene=%ff").status, 400);
  for (const std::string& body :
       {std::string("\xff\xfe{}"), std::string("{\"name\": \"\xff\"}"),
        std::string("{\"bodies\": [], \"\xc3\x28\": 1}"), std::string("[\"\xed\xa0\x80\"]")}) {
    SCOPED_TRACE(body);
    expect_client_error(http.Post("/v1/scenes", body));
  }
  expect_client_error(
      http.Post("/v1/meshes?format=obj", "v 0 0 \xff\nf 1 2 3\n", {"Content-Type: model/obj"}));
  // An Idempotency-Key is an RFC 8941 String: printable ASCII. Others are refused, naming
  // the header, and no job is queued; a key that is one works.
  const HttpReply scene = http.Post("/v1/scenes", Example("tower.json"));
  ASSERT_EQ(scene.status, 201) << scene.body;
  const std::string plans = "/v1/scenes/" + Body(scene)["id"].get<std::string>() + "/plans";
  for (const char* key : {"k\xff", "caf\xc3\xa9"}) {
    SCOPED_TRACE(key);
    const HttpReply refused =
        http.Post(plans, R"({"optimizations": ["C"], "threads": 1})",
                  {"Content-Type: application/json", std::string("Idempotency-Key: ") + key});
    expect_client_error(refused);
    EXPECT_EQ(refused.status, 400);
    EXPECT_THAT(refused.body, HasSubstr("Idempotency-Key"));
  }
  EXPECT_EQ(Body(http.Get("/v1/jobs"))["items"].size(), 0u);
  const HttpReply first = http.Post(plans, R"({"optimizations": ["C"], "threads": 1})",
                                    {"Content-Type: application/json", "Idempotency-Key: k~1"});
  EXPECT_EQ(first.status, 202) << first.body;
  expect_client_error(http.Post(plans, R"({"optimizations": ["A"], "threads": 1})",
                                {"Content-Type: application/json", "Idempotency-Key: k~1"}));
  ExpectHealthy();
}

// A JSON string or key with a NUL (\u0000) is refused naming it: PostgreSQL's text holds no
// NUL, and cut a scene's name short at it while SQLite kept it whole.
TEST_P(HostileHttpTest, NulInAJsonStringIsRefusedNamingIt) {
  HttpClient http(server_.port(), 5.0);
  json scene = json::parse(Example("tower.json"));
  scene["name"] = std::string("a\0b", 3);
  HttpReply r = http.Post("/v1/scenes", scene.dump());
  EXPECT_GE(r.status, 400) << r.body;
  EXPECT_LT(r.status, 500) << r.body;
  EXPECT_THAT(r.body, HasSubstr("/name")) << r.body;
  EXPECT_THAT(r.body, HasSubstr("NUL")) << r.body;
  r = http.Post("/v1/scenes", R"({"bodies": [], "a\u0000": 1})");
  EXPECT_GE(r.status, 400) << r.body;
  EXPECT_LT(r.status, 500) << r.body;
  EXPECT_THAT(r.body, HasSubstr("NUL")) << r.body;
  EXPECT_EQ(Body(http.Get("/v1/scenes"))["items"].size(), 0u);
  ExpectHealthy();
}

// Unknown routes are 404 and a known path with another method is 405, both problem+json.
TEST_P(HostileHttpTest, UnknownRoutesAre404AndWrongMethodsAre405) {
  HttpClient http(server_.port(), 5.0);
  // `/` is the viewer's page; its files are under /assets and /vendor only.
  for (const char* target : {"/nope", "/v2/scenes", "/v1/scenes/a/b/c", "/v1/jobs/x/y",
                             "/healthz/extra", "/v1/", "/index.html", "/v1/scenes/x/plans/y",
                             "/assets", "/assets/", "/vendor/", "/assets/x/app.js"}) {
    SCOPED_TRACE(target);
    ExpectProblem(http.Get(target), 404, "not-found");
  }
  ExpectProblem(http.Request("DELETE", "/healthz"), 405, "method-not-allowed");
  ExpectProblem(http.Post("/", "{}"), 405, "method-not-allowed");
  ExpectProblem(http.Request("PUT", "/v1/scenes", "{}", {"Content-Type: application/json"}), 405,
                "method-not-allowed");
  ExpectProblem(http.Request("PATCH", "/v1/jobs", "{}", {"Content-Type: application/json"}), 405,
                "method-not-allowed");
  ExpectProblem(http.Post("/healthz", "{}"), 405, "method-not-allowed");
  ExpectProblem(http.Request("PUT", "/v1/meshes/abc", "{}", {"Content-Type: application/json"}),
                405, "method-not-allowed");
  // A method httplib does not know is refused by httplib itself, still as a problem.
  const HttpReply odd = http.Raw(Head("BREW", "/healthz", {}));
  EXPECT_EQ(odd.status, 400) << odd.body;
  EXPECT_EQ(odd.Header("Content-Type"), "application/problem+json");
  ExpectNoExceptionText(odd);
  ExpectHealthy();
}

// Path traversal in every spelling is a 404 and never returns a file of the host.
TEST_P(HostileHttpTest, PathTraversalIs404AndNeverAFile) {
  HttpClient http(server_.port(), 5.0);
  const char* targets[] = {
      "/../../etc/passwd",
      "/%2e%2e/%2e%2e/etc/passwd",
      "/%2E%2E/%2E%2E/etc/passwd",
      "/v1/meshes/..%2f..%2fetc%2fpasswd",
      "/v1/meshes/..%2f..%2fetc%2fpasswd/data",
      "/v1/meshes/%2e%2e%2f%2e%2e%2fetc%2fpasswd/data",
      "/v1/meshes/..%252f..%252fetc%252fpasswd/data",
      "//etc/passwd",
      "/v1/scenes/../../etc/passwd",
      "/v1/scenes/..%5c..%5cetc%5cpasswd",
      "/..%00/etc/passwd",
      "/openapi.json/../../../etc/passwd",
      "/v1/graphs/..%2f..%2f..%2fetc%2fpasswd/nodes",
      // The viewer's files are names in a map, never paths.
      "/assets/..%2f..%2f..%2f..%2f..%2fetc%2fpasswd",
      "/assets/%2e%2e%2f%2e%2e%2f%2e%2e%2f%2e%2e%2fetc%2fpasswd",
      "/assets/../../../../etc/passwd",
      "/assets/..%5c..%5c..%5cetc%5cpasswd",
      "/assets/%2fetc%2fpasswd",
      "/vendor/..%2f..%2f..%2f..%2f..%2fetc%2fpasswd",
      "/vendor/three%2fbuild%2fthree.module.js",
      "/assets/..%2fREADME.md",
      "/assets/%2e%2e",
  };
  for (const char* target : targets) {
    SCOPED_TRACE(target);
    const HttpReply r = http.Get(target);
    ExpectProblem(r, 404, "not-found");
    EXPECT_THAT(r.body, Not(HasSubstr("root:")));
  }
  // A mesh id of ".." is just an id that is not stored.
  ExpectProblem(http.Get("/v1/meshes/%2e%2e/data"), 404, "not-found");
  ExpectHealthy();
}

// A 9000-byte request line is refused (414 or 400); one just under httplib's 8 KiB limit is
// routed normally (a 404), without the route regexes blowing the stack.
TEST_P(HostileHttpTest, OversizedRequestLineIsRefused) {
  HttpClient http(server_.port(), 5.0);
  const HttpReply huge = http.Raw(Head("GET", "/v1/scenes/" + std::string(9000, 'a'), {}));
  EXPECT_TRUE(huge.status == 414 || huge.status == 400) << huge.status;
  EXPECT_EQ(huge.Header("Content-Type"), "application/problem+json");
  ExpectNoExceptionText(huge);
  const HttpReply long_id = http.Get("/v1/meshes/" + std::string(2000, 'a'));
  ExpectProblem(long_id, 404, "not-found");
  // Longer paths are refused before routing (whose regex matcher recurses per character).
  const HttpReply longer_id = http.Get("/v1/meshes/" + std::string(8000, 'a'));
  ExpectProblem(longer_id, 414, "uri-too-long");
  EXPECT_NE(Body(longer_id)["detail"].get<std::string>().find("at most 2048"), std::string::npos);
  // A 9000-byte header line is a 400.
  const HttpReply header = http.Raw(Head("GET", "/healthz", {"X-Long: " + std::string(9000, 'b')}));
  ExpectProblem(header, 400, "bad-request");
  ExpectHealthy();
}

// A client-sent REMOTE_ADDR header changes nothing: the same answers as without it.
TEST_P(HostileHttpTest, SpoofedRemoteAddrHeaderChangesNothing) {
  HttpClient http(server_.port(), 5.0);
  const HttpReply plain = http.Get("/healthz");
  const HttpReply spoofed =
      http.Request("GET", "/healthz", "", {"REMOTE_ADDR: 10.9.9.9", "X-Forwarded-For: 10.9.9.9"});
  EXPECT_EQ(spoofed.status, plain.status);
  EXPECT_EQ(spoofed.body, plain.body);
  for (const auto& [name, value] : spoofed.headers)
    EXPECT_THAT(value, Not(HasSubstr("10.9.9.9"))) << name;
  const HttpReply created =
      http.Request("POST", "/v1/scenes", Example("tower.json"),
                   {"Content-Type: application/json", "REMOTE_ADDR: 10.9.9.9", "REMOTE_PORT: 1"});
  ASSERT_EQ(created.status, 201) << created.body;
  EXPECT_EQ(http.Get("/v1/scenes/" + Body(created)["id"].get<std::string>()).status, 200);
  const HttpReply problem = http.Request("GET", "/nope", "", {"REMOTE_ADDR: 10.9.9.9"});
  ExpectProblem(problem, 404, "not-found");
  EXPECT_THAT(problem.body, Not(HasSubstr("10.9.9.9")));
  ExpectHealthy();
}

// Eight clients sending bad requests at once: every one answered, then the server serves.
TEST_P(HostileHttpTest, ManyConcurrentBadRequestsLeaveTheServerServing) {
  const std::string deep = std::string(20000, '[') + std::string(20000, ']');
  const std::vector<std::string> raws = {
      Head("POST", "/v1/scenes", {"Transfer-Encoding: chunked"}) + "0\r\n\r\n",
      Head("POST", "/v1/scenes", {"Content-Encoding: gzip", "Content-Length: 3"}) + "abc",
      Head("POST", "/v1/scenes", {}),
      Head("POST", "/v1/scenes", {"Content-Type: application/json", "Content-Length: 99999999999"}),
      Head("GET", "/../../etc/passwd", {}),
      Head("POST", "/v1/scenes",
           {"Content-Type: application/json", "Content-Length: " + std::to_string(deep.size())}) +
          deep,
      Head("POST", "/v1/scenes", {"Content-Type: application/json", "Content-Length: 5"}) + "{[}]x",
      Head("DELETE", "/healthz", {}),
  };
  const std::vector<int> expected = {411, 415, 411, 413, 404, 400, 400, 405};
  constexpr int kThreads = 8, kPerThread = 40;
  std::atomic<int> wrong{0}, answered{0};
  const int port = server_.port();
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      HttpClient http(port, 10.0);
      for (int i = 0; i < kPerThread; ++i) {
        const size_t k = static_cast<size_t>(t + i) % raws.size();
        const HttpReply r = http.Raw(raws[k]);
        if (r.status != 0) ++answered;
        if (r.status != expected[k] || r.headers.count("exception_what") != 0) ++wrong;
      }
    });
  }
  for (std::thread& t : threads)
    t.join();
  EXPECT_EQ(answered.load(), kThreads * kPerThread);
  EXPECT_EQ(wrong.load(), 0);
  ExpectHealthy();
  HttpClient http(port, 10.0);
  EXPECT_EQ(http.Post("/v1/scenes", Example("tower.json")).status, 201);
  const std::string metrics = http.Get("/metrics").body;
  EXPECT_THAT(metrics, HasSubstr("411"));
}

// 200 simultaneous connects are all answered within seconds: the listen backlog is raised
// from httplib's 5 (which gave 1-11 s SYN-retransmit stalls and failures).
TEST_P(HostileHttpTest, BurstOf200ConnectsIsAnswered) {
  constexpr int kClients = 200;
  const int port = server_.port();
  std::atomic<int> ready{0}, ok{0};
  std::atomic<bool> go{false};
  std::vector<double> seconds(kClients, -1.0);
  std::vector<std::thread> threads;
  threads.reserve(kClients);
  for (int i = 0; i < kClients; ++i) {
    threads.emplace_back([&, i] {
      HttpClient http(port, 10.0);
      ++ready;
      while (!go.load())
        std::this_thread::yield();
      const auto start = Clock::now();
      const HttpReply r =
          http.Raw("GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
      seconds[static_cast<size_t>(i)] = SecondsSince(start);
      if (r.status == 200) ++ok;
    });
  }
  while (ready.load() < kClients)
    std::this_thread::yield();
  const auto start = Clock::now();
  go = true;
  for (std::thread& t : threads)
    t.join();
  const double total = SecondsSince(start);
  double worst = 0;
  for (double s : seconds)
    worst = std::max(worst, s);
  RecordProperty("burst_max_ms", static_cast<int>(worst * 1000));
  EXPECT_EQ(ok.load(), kClients);
  // A dropped SYN is retransmitted after 1 s, then 3 s: stalls of that size mean overflow.
  EXPECT_LT(worst, 3.0) << "slowest connect+reply";
  EXPECT_LT(total, 5.0);
  ExpectHealthy();
}

DISMANTLE_ON_EACH_ENGINE(HostileHttpTest);

}  // namespace
}  // namespace dismantle
