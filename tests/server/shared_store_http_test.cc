// End-to-end on a shared store: several `dismantle serve` and `dismantle worker` processes on
// one PostgreSQL database (a new database on the tests' server per test), and remembered
// verdicts on both stores.

#include <signal.h>

#include <chrono>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/http_client.h"
#include "tests/support/http_testing.h"
#include "tests/support/sanitizers.h"
#include "tests/support/server_process.h"
#include "tests/support/test_postgres.h"

namespace dismantle {
namespace {

using nlohmann::json;
using testing::Body;
using testing::Example;
using testing::HttpClient;
using testing::HttpReply;
using testing::SecondsSince;
using testing::ServerProcess;
using testing::WaitForJob;
using testing::WorkerProcess;

// Every node of a graph as "mask decision", in the order the server pages them.
std::vector<std::string> GraphNodes(HttpClient& http, const std::string& graph_id) {
  std::vector<std::string> nodes;
  std::string token;
  for (int pages = 0; pages < 1000; ++pages) {
    std::string target = "/v1/graphs/" + graph_id + "/nodes?page_size=1000";
    if (!token.empty()) target += "&page_token=" + token;
    const json page = Body(http.Get(target));
    if (!page.contains("items")) {
      ADD_FAILURE() << page.dump();
      break;
    }
    for (const json& node : page["items"])
      nodes.push_back(node["mask"].get<std::string>() + " " + node.value("decision", ""));
    token = page.value("next_page_token", "");
    if (token.empty()) break;
  }
  return nodes;
}

// Posts `scene` and a plan with `request` on it; returns the job id ("" on failure).
std::string PostPlan(HttpClient& http, const std::string& scene, const std::string& request,
                     std::string* scene_id = nullptr) {
  HttpReply created = http.Post("/v1/scenes", scene);
  EXPECT_EQ(created.status, 201) << created.body;
  const std::string id = Body(created).value("id", "");
  if (scene_id != nullptr) *scene_id = id;
  HttpReply accepted = http.Post("/v1/scenes/" + id + "/plans", request);
  EXPECT_EQ(accepted.status, 202) << accepted.body;
  return Body(accepted).value("id", "");
}

// The plan of experiment 3 without optimizations on one thread: about 60 checks, long enough
// to stop a process in the middle.
constexpr const char* kSlowPlan = R"({"optimizations": "none", "threads": 1})";

class SharedStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Result<std::string> url = testing::CreateTestDatabase();
    ASSERT_TRUE(url) << url.error().ToString();
    url_ = *url;
  }
  // A server on the shared database; `workers` jobs at once ("0": only serves).
  void StartServer(ServerProcess& server, const std::string& workers,
                   std::vector<std::string> more = {}) {
    server.UseDatabase(url_);
    more.insert(more.end(), {"--workers", workers, "--lease", "3"});
    ASSERT_TRUE(server.Start(more)) << server.log();
  }
  void StartWorker(WorkerProcess& worker) {
    ASSERT_TRUE(worker.Start(url_, {"--lease", "3"})) << worker.log();
  }

  std::string url_;
};

// The reference: the same plan in one process on SQLite.
std::vector<std::string> SingleProcessGraph(const std::string& scene, const std::string& request) {
  ServerProcess alone;
  EXPECT_TRUE(alone.Start()) << alone.log();
  HttpClient http(alone.port());
  const std::string job_id = PostPlan(http, scene, request);
  const json job = WaitForJob(http, job_id, 120 * testing::kSanitizerFactor);
  EXPECT_EQ(job["state"], "succeeded") << job.dump();
  return GraphNodes(http, job.value("graph", ""));
}

// Two servers that run no jobs and one worker: a plan posted to one server runs on the worker,
// its events reach a client of the other server, and its graph is the single-process one.
TEST_F(SharedStoreTest, APlanPostedToOneServerIsWatchedFromTheOther) {
  ServerProcess a, b;
  StartServer(a, "0");
  StartServer(b, "0");
  WorkerProcess worker;
  StartWorker(worker);
  HttpClient to_a(a.port()), to_b(b.port());
  const std::string job_id = PostPlan(to_a, Example("tower.json"), R"({"optimizations": "AC"})");
  ASSERT_FALSE(job_id.empty());
  const auto events = to_b.Events("/v1/jobs/" + job_id + "/events", "done", 60);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().first, "done");
  const json done = json::parse(events.back().second, nullptr, false);
  EXPECT_EQ(done.value("state", ""), "succeeded") << events.back().second;
  const json job = Body(to_b.Get("/v1/jobs/" + job_id));
  EXPECT_EQ(job["state"], "succeeded");
  EXPECT_EQ(GraphNodes(to_b, job["graph"]),
            SingleProcessGraph(Example("tower.json"), R"({"optimizations": "AC"})"));
  // A cancel asked of server B stops a plan that the worker runs.
  const std::string slow = PostPlan(to_a, Example("experiment3.json"), kSlowPlan);
  for (int i = 0; i < 500 && Body(to_b.Get("/v1/jobs/" + slow))["state"] != "running"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(to_b.Post("/v1/jobs/" + slow + ":cancel", "").status, 202);
  const json cancelled = WaitForJob(to_a, slow, 20);
  EXPECT_EQ(cancelled["state"], "cancelled") << cancelled.dump();
  EXPECT_LT(SecondsSince(start), 5.0);
}

// kill -9 of the worker in the middle of a plan: its lease runs out, a second worker claims
// the job again, and the graph is the one of an undisturbed run.
TEST_F(SharedStoreTest, AKilledWorkersPlanIsClaimedAgain) {
  ServerProcess server;
  StartServer(server, "0");
  WorkerProcess first, second;
  StartWorker(first);
  HttpClient http(server.port());
  const std::string job_id = PostPlan(http, Example("experiment3.json"), kSlowPlan);
  for (int i = 0; i < 500; ++i) {
    const json job = Body(http.Get("/v1/jobs/" + job_id));
    if (job["state"] == "running" && !job["progress"].is_null()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(first.Stop(SIGKILL), 128 + SIGKILL);
  StartWorker(second);
  const json job = WaitForJob(http, job_id, 180 * testing::kSanitizerFactor);
  ASSERT_EQ(job["state"], "succeeded") << job.dump() << second.log();
  EXPECT_EQ(job["attempts"], 2) << job.dump();
  EXPECT_EQ(GraphNodes(http, job["graph"]),
            SingleProcessGraph(Example("experiment3.json"), kSlowPlan));
}

// Without any process that runs jobs, a plan stays queued; SIGTERM of a worker puts its plan
// back at once (no lease to wait for) without counting the attempt.
TEST_F(SharedStoreTest, AStoppedWorkerGivesItsPlanBack) {
  ServerProcess server;
  StartServer(server, "0");
  HttpClient http(server.port());
  const std::string job_id = PostPlan(http, Example("experiment3.json"), kSlowPlan);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_EQ(Body(http.Get("/v1/jobs/" + job_id))["state"], "queued");
  WorkerProcess worker;
  StartWorker(worker);
  for (int i = 0; i < 500 && Body(http.Get("/v1/jobs/" + job_id))["state"] != "running"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(worker.Stop(SIGTERM), 0);
  const json back = Body(http.Get("/v1/jobs/" + job_id));
  EXPECT_EQ(back["state"], "queued") << back.dump();
  EXPECT_EQ(back["attempts"], 0) << back.dump();
}

// A worker refuses a SQLite database: it cannot be shared.
TEST(WorkerTest, RefusesAStoreThatIsNotShared) {
  ServerProcess files;  // only for its folder and RunOnce
  std::string err;
  EXPECT_EQ(files.RunOnce({"worker", "--db", files.db_path()}, 20, &err), 2) << err;
  EXPECT_NE(err.find("postgresql://"), std::string::npos) << err;
}

// Remembered verdicts, on either store: the same plan again simulates nothing (every check is
// remembered) and gives the same graph; another optimization or goal on the same scene reuses
// them too, and so does the same scene uploaded again.
class RememberedVerdictsTest : public ::testing::TestWithParam<std::string> {};

TEST_P(RememberedVerdictsTest, APlanAgainSimulatesNothingTwice) {
  ServerProcess server;
  if (GetParam() == "postgresql") {
    Result<std::string> url = testing::CreateTestDatabase();
    ASSERT_TRUE(url) << url.error().ToString();
    server.UseDatabase(*url);
  }
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port());
  std::string scene_id;
  const std::string request = R"({"optimizations": "none", "threads": 2})";
  const std::string first_id = PostPlan(http, Example("experiment3.json"), request, &scene_id);
  const json first = WaitForJob(http, first_id, 120 * testing::kSanitizerFactor);
  ASSERT_EQ(first["state"], "succeeded") << first.dump();
  const json first_summary = first["summary"];
  EXPECT_EQ(first_summary["remembered"], 0);
  ASSERT_GT(first_summary["attempts"].get<int>(), 10);

  // Planned again on a new upload of the same scene (another id, same geometry).
  const std::string again_id = PostPlan(http, Example("experiment3.json"), request);
  const json again = WaitForJob(http, again_id, 120 * testing::kSanitizerFactor);
  ASSERT_EQ(again["state"], "succeeded") << again.dump();
  EXPECT_EQ(again["summary"]["remembered"], first_summary["attempts"]) << again.dump();
  EXPECT_EQ(again["summary"]["decided_by_statics"], first_summary["decided_by_statics"]);
  EXPECT_EQ(GraphNodes(http, again["graph"]), GraphNodes(http, first["graph"]));
  EXPECT_LT(again["summary"]["wall_seconds"].get<double>(),
            first_summary["wall_seconds"].get<double>() / 5);

  // Another goal on the first scene: its checks are a subset of the graph's.
  HttpReply sequence = http.Post("/v1/scenes/" + scene_id + "/plans",
                                 R"({"goal": "sequence", "optimizations": "none"})");
  ASSERT_EQ(sequence.status, 202) << sequence.body;
  const json seq = WaitForJob(http, Body(sequence)["id"], 60 * testing::kSanitizerFactor);
  ASSERT_EQ(seq["state"], "succeeded") << seq.dump();
  EXPECT_EQ(seq["summary"]["remembered"], seq["summary"]["attempts"]) << seq.dump();

  // Other stability options are other checks: nothing is remembered for them.
  HttpReply other = http.Post("/v1/scenes/" + scene_id + "/plans",
                              R"({"optimizations": "none", "stability": {"simulated_time": 1.4}})");
  ASSERT_EQ(other.status, 202) << other.body;
  const json changed = WaitForJob(http, Body(other)["id"], 120 * testing::kSanitizerFactor);
  ASSERT_EQ(changed["state"], "succeeded") << changed.dump();
  EXPECT_EQ(changed["summary"]["remembered"], 0) << changed.dump();
}

INSTANTIATE_TEST_SUITE_P(Engines, RememberedVerdictsTest, ::testing::Values("sqlite", "postgresql"),
                         [](const ::testing::TestParamInfo<std::string>& engine) {
                           return engine.param;
                         });

}  // namespace
}  // namespace dismantle
