// End-to-end: work that grows with the scene and runs on an HTTP thread is bounded. Before,
// GET /v1/scenes/{id}/contacts on 64 bodies of 64 overlapping boxes took 7.8 s of CPU on the
// connection thread and went on after its client left; four at once made /healthz time out.
// Now such a request has a deadline (--request-time-limit, 503), stops within a moment of its
// client leaving, at most --max-heavy-requests run at once (503 with Retry-After for the
// others), and an answer is kept so that asking again costs nothing.

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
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
using testing::HttpClient;
using testing::HttpReply;
using testing::SecondsSince;
using testing::ServerProcess;
using Clock = std::chrono::steady_clock;

// CPU seconds (user + system) the process has used so far, from /proc.
double CpuSeconds(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t close = text.rfind(')');
  if (close == std::string::npos) return -1.0;
  std::istringstream fields(text.substr(close + 2));
  std::string skip;
  for (int i = 0; i < 11; ++i)
    fields >> skip;  // state ... cmajflt (fields 3-13)
  double utime = 0, stime = 0;
  fields >> utime >> stime;
  return (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

// 64 bodies on an 8 x 8 grid `spacing` apart, each a compound of `parts` boxes of 0.1 m that
// overlap each other and the neighbours' (the scene had 64 of 64, all overlapping: 8
// million box pairs to measure).
std::string OverlappingCompounds(int parts, double spacing) {
  json bodies = json::array();
  for (int i = 0; i < 64; ++i) {
    json shape_parts = json::array();
    for (int k = 0; k < parts; ++k) {
      const double dx = 0.001 * (k % 4), dy = 0.001 * ((k / 4) % 4), dz = 0.001 * (k / 16);
      shape_parts.push_back({{"shape", {{"type", "box"}, {"size", {0.1, 0.1, 0.1}}}},
                             {"pose", {{"position", {dx, dy, dz}}}}});
    }
    bodies.push_back({{"id", i + 1},
                      {"shape", {{"type", "compound"}, {"parts", shape_parts}}},
                      {"density", 500},
                      {"pose", {{"position", {spacing * (i % 8), spacing * (i / 8), 0.05}}}}});
  }
  return json{{"name", "64 x " + std::to_string(parts) + " overlapping boxes"}, {"bodies", bodies}}
      .dump();
}

class HeavyRequestsTest : public ::testing::Test {
 protected:
  void StartWith(const std::vector<std::string>& args) {
    ASSERT_TRUE(server_.Start(args)) << server_.log();
    HttpClient http(server_.port());
    const HttpReply created = http.Post("/v1/scenes", OverlappingCompounds(64, 0.002));
    ASSERT_EQ(created.status, 201) << created.body.substr(0, 400);
    contacts_ = "/v1/scenes/" + Body(created)["id"].get<std::string>() + "/contacts";
  }

  ServerProcess server_;
  std::string contacts_;
};

TEST_F(HeavyRequestsTest, TheContactsOfAHugeSceneStopAtTheRequestTimeLimit) {
  StartWith({"--request-time-limit", "1"});
  HttpClient http(server_.port(), 30.0);
  const auto start = Clock::now();
  const HttpReply r = http.Get(contacts_);
  const double seconds = SecondsSince(start);
  EXPECT_EQ(r.status, 503) << r.body.substr(0, 300);
  EXPECT_EQ(Body(r)["type"], "urn:dismantle:problem:request-time-limit") << r.body;
  EXPECT_NE(Body(r)["detail"].get<std::string>().find("--request-time-limit"), std::string::npos);
  EXPECT_LT(seconds, 3.0);
  // Nothing goes on after the answer.
  const double cpu = CpuSeconds(server_.pid());
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  EXPECT_LT(CpuSeconds(server_.pid()) - cpu, 0.3);
  EXPECT_EQ(http.Get("/healthz").status, 200);
}

TEST_F(HeavyRequestsTest, AClientThatLeavesStopsTheWork) {
  StartWith({"--request-time-limit", "60"});
  {
    HttpClient http(server_.port(), 0.5);  // gives up (and closes) after half a second
    EXPECT_EQ(http.Get(contacts_).status, 0);
  }
  // Within a moment of the close, the server stops computing.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const double cpu = CpuSeconds(server_.pid());
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  EXPECT_LT(CpuSeconds(server_.pid()) - cpu, 0.3) << "the contact graph went on computing";
}

TEST_F(HeavyRequestsTest, BeyondTheConcurrencyLimitRequestsAreRefusedAndHealthzAnswers) {
  StartWith({"--request-time-limit", "3", "--max-heavy-requests", "2"});
  const int port = server_.port();
  std::vector<std::string> types(4);
  std::vector<std::thread> clients;
  for (int i = 0; i < 4; ++i) {
    clients.emplace_back([&, i] {
      HttpClient http(port, 30.0);
      const HttpReply r = http.Get(contacts_);
      types[static_cast<size_t>(i)] = std::to_string(r.status) + " " + Body(r).value("type", "");
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  double worst = 0.0;
  for (int i = 0; i < 5; ++i) {
    HttpClient http(port, 5.0);
    const auto start = Clock::now();
    EXPECT_EQ(http.Get("/healthz").status, 200);
    worst = std::max(worst, SecondsSince(start));
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  for (std::thread& t : clients)
    t.join();
  EXPECT_LT(worst, 0.5) << "slowest /healthz while contacts were computed";
  // Two refused at once for room, two stopped at the time limit.
  std::sort(types.begin(), types.end());
  EXPECT_EQ(types, (std::vector<std::string>{"503 urn:dismantle:problem:busy",
                                             "503 urn:dismantle:problem:busy",
                                             "503 urn:dismantle:problem:request-time-limit",
                                             "503 urn:dismantle:problem:request-time-limit"}));
}

TEST_F(HeavyRequestsTest, AComputedAnswerIsKept) {
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port(), 60.0);
  const HttpReply created = http.Post("/v1/scenes", OverlappingCompounds(4, 0.09));
  ASSERT_EQ(created.status, 201) << created.body.substr(0, 300);
  const std::string contacts = "/v1/scenes/" + Body(created)["id"].get<std::string>() + "/contacts";
  auto start = Clock::now();
  const HttpReply first = http.Get(contacts);
  const double first_s = SecondsSince(start);
  ASSERT_EQ(first.status, 200) << first.body.substr(0, 300);
  EXPECT_EQ(Body(first)["pairs"].size(), 7u * 8 * 2 + 7 * 7 * 2);  // grid neighbours, diagonals
  start = Clock::now();
  const HttpReply again = http.Get(contacts);
  const double again_s = SecondsSince(start);
  EXPECT_EQ(again.body, first.body);
  std::printf("contacts of 64 x 4 boxes: %.3f s, again %.4f s\n", first_s, again_s);
  EXPECT_LT(again_s, 0.05);
}

}  // namespace
}  // namespace dismantle
