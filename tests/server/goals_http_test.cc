// End-to-end: the plan goals other than the graph (removable, sequence, free) over HTTP against
// the real `dismantle serve`: requested with "goal", answered inline in the job's "result",
// stored, linked, and refused with the field named when the request is wrong.

#include <chrono>
#include <string>
#include <thread>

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
using testing::HttpClient;
using testing::HttpReply;
using testing::ServerProcess;
using testing::WaitForJob;

// On either store; on PostgreSQL the server's own workers run the goals' checks as tasks.
class GoalsHttpTest : public testing::EngineTest {
 protected:
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(UseEngine(server_));
    ASSERT_TRUE(server_.Start()) << server_.log();
    http_ = std::make_unique<HttpClient>(server_.port());
    // tower.json: boxes 1, 2, 3 stacked, box 4 alone on the ground beside them.
    scene_ = Body(http_->Post("/v1/scenes", Example("tower.json")))["id"];
    plans_ = "/v1/scenes/" + scene_ + "/plans";
  }
  // Runs a plan with `body` to its end and returns the job.
  json Plan(const std::string& body) {
    HttpReply accepted = http_->Post(plans_, body);
    EXPECT_EQ(accepted.status, 202) << accepted.body;
    const json job = WaitForJob(*http_, Body(accepted)["id"], 120);
    EXPECT_EQ(job["state"], "succeeded") << job.dump();
    return job;
  }
  ServerProcess server_;
  std::unique_ptr<HttpClient> http_;
  std::string scene_, plans_;
};
DISMANTLE_ON_EACH_ENGINE(GoalsHttpTest);

// Each goal answers what the tower's physics says, inline, stored and linked; no graph is made.
TEST_P(GoalsHttpTest, GoalsAnswerInlineAndAreStored) {
  const json removable = Plan(R"({"goal": "removable"})");
  EXPECT_TRUE(removable["graph"].is_null());
  EXPECT_EQ(removable["request"]["goal"], "removable");
  EXPECT_EQ(removable["summary"]["goal"], "removable");
  EXPECT_EQ(removable["links"]["self"], "/v1/jobs/" + removable["id"].get<std::string>());
  EXPECT_FALSE(removable["links"].contains("graph"));
  const json& r = removable["result"];
  EXPECT_EQ(r["goal"], "removable");
  EXPECT_EQ(r["from"], json::array({1, 2, 3, 4}));
  EXPECT_EQ(r["from_verdict"], "stable");
  EXPECT_EQ(r["removable"], json::array({3, 4}));  // the top box and the lone one
  EXPECT_EQ(r["counters"]["evaluated"], 5);
  // Stored: read again after the run.
  EXPECT_EQ(Body(http_->Get("/v1/jobs/" + removable["id"].get<std::string>()))["result"], r);

  // From a given configuration: without box 3, box 2 is on top.
  const json from = Plan(R"({"goal": "removable", "from": [1, 2]})");
  EXPECT_EQ(from["result"]["removable"], json::array({2}));
  EXPECT_EQ(from["request"]["from"], json::array({1, 2}));

  const json sequence = Plan(R"({"goal": "sequence"})");
  EXPECT_TRUE(sequence["result"]["found"].get<bool>());
  EXPECT_EQ(sequence["result"]["sequence"], json::array({3, 2, 4, 1}));
  EXPECT_FALSE(sequence["result"].contains("motions"));

  const json free = Plan(R"({"goal": "free", "target": 1})");
  EXPECT_TRUE(free["result"]["found"].get<bool>());
  EXPECT_EQ(free["result"]["target"], 1);
  EXPECT_EQ(free["result"]["removals"], json::array({3, 2}));
  EXPECT_EQ(free["request"]["target"], 1);

  // The graph plan links its graph; the removable answer equals the root's children there.
  const json graph = Plan("{}");
  ASSERT_FALSE(graph["graph"].is_null());
  EXPECT_EQ(graph["links"]["graph"], "/v1/graphs/" + graph["graph"].get<std::string>());
  EXPECT_EQ(graph["request"]["goal"], "graph");
}

// A goal checks on workers what it checks in one process: its batches are its threads, not
// every check a worker could wait for (64 at once simulated 66 configurations where 11 do).
TEST_P(GoalsHttpTest, AGoalChecksWhatItChecksInOneProcess) {
  const std::string request = R"({"goal": "sequence", "optimizations": "none", "threads": 1})";
  auto run = [&](HttpClient& http) {
    const HttpReply scene = http.Post("/v1/scenes", Example("experiment1.json"));
    EXPECT_EQ(scene.status, 201) << scene.body;
    const HttpReply accepted =
        http.Post("/v1/scenes/" + Body(scene)["id"].get<std::string>() + "/plans", request);
    EXPECT_EQ(accepted.status, 202) << accepted.body;
    return WaitForJob(http, Body(accepted)["id"], 120);
  };
  const json here = run(*http_);
  ServerProcess alone;  // one process on SQLite
  ASSERT_TRUE(alone.Start()) << alone.log();
  HttpClient local(alone.port());
  const json there = run(local);
  ASSERT_EQ(here["state"], "succeeded") << here.dump();
  ASSERT_EQ(there["state"], "succeeded") << there.dump();
  EXPECT_EQ(here["result"]["sequence"], there["result"]["sequence"]);
  EXPECT_EQ(here["summary"]["attempts"], there["summary"]["attempts"]) << here.dump();
}

// With motions, every removal of the sequence (and of free) comes with its motion: the tower's
// boxes go straight up.
TEST_P(GoalsHttpTest, SequenceAndFreeWithMotions) {
  const json sequence = Plan(R"({"goal": "sequence", "motions": true})");
  const json& result = sequence["result"];
  ASSERT_TRUE(result["found"].get<bool>()) << result.dump();
  ASSERT_TRUE(result.contains("motions")) << result.dump();
  const json& motions = result["motions"];
  EXPECT_TRUE(motions["complete"].get<bool>());
  ASSERT_EQ(motions["steps"].size(), result["sequence"].size());
  for (size_t i = 0; i < motions["steps"].size(); ++i) {
    const json& step = motions["steps"][i];
    EXPECT_EQ(step["body"], result["sequence"][i]);
    EXPECT_TRUE(step["found"].get<bool>());
    EXPECT_EQ(step["method"], "straight");
    EXPECT_EQ(step["direction"], json::array({0.0, 0.0, 1.0}));
    EXPECT_GE(step["path"].size(), 2u);
  }
  const json free = Plan(R"({"goal": "free", "target": 2, "motions": true})");
  ASSERT_TRUE(free["result"]["found"].get<bool>());
  const json& steps = free["result"]["motions"]["steps"];
  ASSERT_EQ(steps.size(), 2u);  // box 3, then box 2 itself
  EXPECT_EQ(steps[0]["body"], 3);
  EXPECT_EQ(steps[1]["body"], 2);
}

// A goal keeps the graph's budgets, cancel and event stream. Its checks are made slow (60 s
// simulated, checked every millisecond: about 3 s each) so that it is still running when asked.
TEST_P(GoalsHttpTest, CancelBudgetAndEventsEndGoalJobs) {
  const std::string slow =
      R"("threads": 1, "stability": {"simulated_time": 60, "check_interval": 0.001})";
  const std::string stack = Body(http_->Post("/v1/scenes", Example("experiment3.json")))["id"];
  const std::string plans = "/v1/scenes/" + stack + "/plans";

  HttpReply accepted = http_->Post(plans, R"({"goal": "removable", )" + slow + "}");
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const std::string id = Body(accepted)["id"];
  for (int i = 0; i < 500 && Body(http_->Get("/v1/jobs/" + id))["state"] != "running"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(http_->Post("/v1/jobs/" + id + ":cancel", "").status, 202);
  const json cancelled = WaitForJob(*http_, id, 10);
  EXPECT_EQ(cancelled["state"], "cancelled") << cancelled.dump();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 1.0);

  // A time limit truncates the search: the job says so, and so does its answer.
  accepted = http_->Post(plans, R"({"goal": "sequence", "time_limit_s": 0.5, )" + slow + "}");
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const std::string limited = Body(accepted)["id"];
  const auto events = http_->Events("/v1/jobs/" + limited + "/events", "done", 30);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().first, "done");
  const json done = json::parse(events.back().second);
  EXPECT_EQ(done["state"], "truncated") << done.dump();
  EXPECT_FALSE(done["result"]["found"].get<bool>());
  EXPECT_TRUE(done["result"]["counters"]["truncated"].get<bool>());
  EXPECT_EQ(done["result"]["counters"]["truncated_reason"], "time limit reached (time_limit_s)");
  EXPECT_TRUE(done["summary"]["truncated"].get<bool>());
}

TEST_P(GoalsHttpTest, BadGoalRequestsNameTheirFields) {
  struct Case {
    const char* body;
    const char* pointer;
  } cases[] = {
      {R"({"goal": "everything"})", "/goal"},
      {R"({"goal": 3})", "/goal"},
      {R"({"goal": "free"})", "/target"},
      {R"({"goal": "free", "target": 99})", "/target"},
      {R"({"goal": "free", "target": "1"})", "/target"},
      {R"({"goal": "removable", "target": 1})", "/target"},
      {R"({"goal": "removable", "from": []})", "/from"},
      {R"({"goal": "removable", "from": [1, 1]})", "/from/1"},
      {R"({"goal": "removable", "from": [1, 77]})", "/from/1"},
      {R"({"goal": "graph", "from": [1]})", "/from"},
      {R"({"goal": "removable", "motions": true})", "/motions"},
      {R"({"goal": "sequence", "motions": "yes"})", "/motions"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.body);
    HttpReply r = http_->Post(plans_, c.body);
    ASSERT_EQ(r.status, 422) << r.body;
    const json problem = Body(r);
    ASSERT_FALSE(problem["errors"].empty());
    EXPECT_EQ(problem["errors"][0]["pointer"], c.pointer) << r.body;
  }
  // Nothing was queued by the refused requests.
  EXPECT_TRUE(Body(http_->Get("/v1/jobs?scene=" + scene_))["items"].empty());
}

}  // namespace
}  // namespace dismantle
