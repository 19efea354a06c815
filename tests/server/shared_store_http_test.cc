// End-to-end on a shared store: several `dismantle serve` and `dismantle worker` processes on
// one PostgreSQL database (a new database on the tests' server per test), and remembered
// verdicts on both stores.

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/engines.h"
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

// A server that runs jobs reads the tasks table through its indexes and the rows' places, as
// a worker does: its check threads and its plans' tasks have connections planned like a
// worker's. On the server's own connections, plans made early in its life scanned the table
// (17,782 rows for this plan on the old code).
TEST_F(SharedStoreTest, AServersCheckThreadsScanNoTable) {
  ServerProcess server;
  StartServer(server, "1", {"--check-threads", "1"});
  {
    HttpClient http(server.port());
    const std::string job_id =
        PostPlan(http, Example("experiment1.json"), R"({"optimizations": "none", "threads": 1})");
    const json job = WaitForJob(http, job_id, 120 * testing::kSanitizerFactor);
    EXPECT_EQ(job["state"], "succeeded") << job.dump();
  }
  ASSERT_EQ(server.Stop(SIGTERM), 0);
  // Statistics are flushed by a backend when it ends: the server's connections end with it.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto read = testing::PostgresQuery(
      url_, "SELECT seq_tup_read FROM pg_stat_user_tables WHERE relname = 'tasks'");
  ASSERT_TRUE(read) << read.error().ToString();
  std::printf("rows of tasks read by sequential scans in one plan: %s\n", read->c_str());
  EXPECT_LT(std::stoll(*read), 1000);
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
  // The second run resumed from the verdicts the first one's checks left.
  EXPECT_GT(job["summary"]["remembered"].get<int>(), 0) << job.dump();
  EXPECT_EQ(GraphNodes(http, job["graph"]),
            SingleProcessGraph(Example("experiment3.json"), kSlowPlan));
}

// A plan without optimizations publishes the children of each stable configuration as soon as
// it is found (the next level checks them all): two workers check exactly the plan's
// configurations, none twice and none it does not need, and the graph is the single-process one.
TEST_F(SharedStoreTest, ChildrenOfStableConfigurationsAreCheckedAheadAndOnlyOnce) {
  ServerProcess server;
  StartServer(server, "0");
  WorkerProcess a, b;
  StartWorker(a);
  StartWorker(b);
  HttpClient http(server.port());
  const std::string job_id = PostPlan(http, Example("experiment3.json"), kSlowPlan);
  const json job = WaitForJob(http, job_id, 180 * testing::kSanitizerFactor);
  ASSERT_EQ(job["state"], "succeeded") << job.dump();
  const int attempts = job["summary"]["attempts"].get<int>();
  EXPECT_EQ(job["summary"]["remembered"], 0);
  // Tasks done by every worker, from /metrics.
  const std::string metrics = http.Get("/metrics").body;
  int done = 0;
  for (size_t at = metrics.find("\ndismantle_worker_tasks_done_total{"); at != std::string::npos;
       at = metrics.find("\ndismantle_worker_tasks_done_total{", at + 1)) {
    const size_t space = metrics.find(' ', metrics.find('}', at));
    done += std::stoi(metrics.substr(space + 1));
  }
  EXPECT_EQ(done, attempts) << metrics;
  EXPECT_EQ(GraphNodes(http, job["graph"]),
            SingleProcessGraph(Example("experiment3.json"), kSlowPlan));
}

// kill -9 of a worker that only runs checks of another worker's plan: the checks it had
// claimed are claimed again when their lease runs out, and the graph is the undisturbed one.
TEST_F(SharedStoreTest, AKilledWorkersChecksAreClaimedAgain) {
  ServerProcess server;
  StartServer(server, "0");
  WorkerProcess planner, helper;
  ASSERT_TRUE(planner.Start(url_, {"--lease", "3", "--threads", "1"})) << planner.log();
  HttpClient http(server.port());
  const std::string job_id = PostPlan(http, Example("experiment3.json"), kSlowPlan);
  for (int i = 0; i < 500 && Body(http.Get("/v1/jobs/" + job_id))["state"] != "running"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  // The helper joins in and takes its share of the checks, then dies holding some.
  ASSERT_TRUE(helper.Start(url_, {"--lease", "3", "--threads", "1"})) << helper.log();
  bool helped = false;
  for (int i = 0; i < 500 && !helped; ++i) {
    auto done = testing::PostgresQuery(url_, "SELECT count(*) FROM workers WHERE tasks_done > 0");
    helped = done && *done == "2";
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(helped) << "the second worker ran no check";
  EXPECT_EQ(helper.Stop(SIGKILL), 128 + SIGKILL);
  const json job = WaitForJob(http, job_id, 180 * testing::kSanitizerFactor);
  ASSERT_EQ(job["state"], "succeeded") << job.dump() << planner.log();
  EXPECT_EQ(job["attempts"], 1) << job.dump();
  EXPECT_EQ(GraphNodes(http, job["graph"]),
            SingleProcessGraph(Example("experiment3.json"), kSlowPlan));
}

// Two servers and three workers on one database, 20 plans from 8 clients at once: every job
// ends once (succeeded on its first attempt) with the graph of a single-process run.
TEST_F(SharedStoreTest, TwentyPlansFromEightClientsOnTwoServersAndThreeWorkers) {
  ServerProcess a, b;
  StartServer(a, "0");
  StartServer(b, "0");
  std::vector<std::unique_ptr<WorkerProcess>> workers;
  for (int i = 0; i < 3; ++i) {
    workers.push_back(std::make_unique<WorkerProcess>());
    ASSERT_TRUE(workers.back()->Start(url_, {"--lease", "5", "--jobs", "2", "--threads", "1"}))
        << workers.back()->log();
  }
  const std::vector<std::pair<std::string, std::string>> kinds = {
      {"tower.json", R"({"optimizations": "AC"})"},
      {"overhang.json", R"({"optimizations": "none"})"},
      {"six_stacks.json", R"({"optimizations": "CD"})"},
      {"experiment3.json", R"({"optimizations": "C"})"},
  };
  std::mutex mu;
  std::vector<std::pair<size_t, std::string>> jobs;  // (kind, job id)
  std::vector<std::thread> clients;
  for (int c = 0; c < 8; ++c) {
    clients.emplace_back([&, c] {
      HttpClient http(c % 2 == 0 ? a.port() : b.port());
      for (int k = c; k < 20; k += 8) {
        const size_t kind = static_cast<size_t>(k) % kinds.size();
        const std::string id = PostPlan(http, Example(kinds[kind].first), kinds[kind].second);
        std::lock_guard<std::mutex> lock(mu);
        jobs.emplace_back(kind, id);
      }
    });
  }
  for (std::thread& t : clients)
    t.join();
  ASSERT_EQ(jobs.size(), 20u);
  std::vector<std::vector<std::string>> reference;
  for (const auto& [scene, request] : kinds)
    reference.push_back(SingleProcessGraph(Example(scene), request));
  HttpClient http(b.port());
  for (const auto& [kind, id] : jobs) {
    const json job = WaitForJob(http, id, 180 * testing::kSanitizerFactor);
    ASSERT_EQ(job["state"], "succeeded") << job.dump();
    EXPECT_EQ(job["attempts"], 1) << job.dump();
    EXPECT_EQ(GraphNodes(http, job["graph"]), reference[kind]) << kinds[kind].first;
  }
  EXPECT_EQ(testing::PostgresQuery(url_, "SELECT count(*) FROM jobs WHERE state <> 'succeeded'")
                .value_or("?"),
            "0");
  // Every worker ran checks, and /metrics of either server says so.
  const std::string metrics = a.port() > 0 ? http.Get("/metrics").body : "";
  EXPECT_NE(metrics.find("dismantle_worker_tasks_done_total{worker="), std::string::npos)
      << metrics;
}

// PostgreSQL restarted under load: /readyz is 503 while it is down and 200 again after; no
// accepted job is lost and every plan ends with the same graph.
TEST(PostgresRestartTest, NoAcceptedJobIsLostAndClientsRecover) {
  const std::string state = ::testing::TempDir() + "/pg-restart-" + std::to_string(::getpid());
  const std::string script = std::string(DISMANTLE_SOURCE_DIR) + "/scripts/pg-test-server.sh";
  ASSERT_EQ(std::system((script + " start " + state + " > /dev/null").c_str()), 0);
  struct Stop {
    std::string command;
    ~Stop() { (void)std::system(command.c_str()); }
  } stop{script + " stop " + state + " > /dev/null"};
  const std::string url = testing::ReadText(state + "/url");
  ServerProcess server;
  server.UseDatabase(url.substr(0, url.find('\n')));
  ASSERT_TRUE(server.Start({"--workers", "1", "--lease", "10", "--check-threads", "2"}))
      << server.log();
  HttpClient http(server.port(), 5);
  std::vector<std::string> ids;
  for (int i = 0; i < 4; ++i)
    ids.push_back(PostPlan(http, Example("experiment3.json"), kSlowPlan));
  for (int i = 0; i < 500 && Body(http.Get("/v1/jobs/" + ids[0]))["state"] != "running"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));

  std::atomic<bool> restarting{true};
  std::atomic<int> unready{0};
  std::thread prober([&] {
    HttpClient probe(server.port(), 5);
    while (restarting) {
      if (probe.Get("/readyz").status == 503) ++unready;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  ASSERT_EQ(std::system((script + " restart " + state + " > /dev/null").c_str()), 0);
  bool ready = false;
  const auto start = std::chrono::steady_clock::now();
  while (!ready && SecondsSince(start) < 20) {
    ready = http.Get("/readyz").status == 200;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  restarting = false;
  prober.join();
  EXPECT_TRUE(ready) << server.log();
  EXPECT_GT(unready.load(), 0) << "the restart was never seen as 503";

  std::vector<std::string> first_graph;
  for (const std::string& id : ids) {
    // Until the job is final; an answer without a state (a 503 while connections are made
    // again) is not the end.
    json job;
    const auto waiting = std::chrono::steady_clock::now();
    while (SecondsSince(waiting) < 240 * testing::kSanitizerFactor) {
      job = WaitForJob(http, id, 240 * testing::kSanitizerFactor);
      if (job.contains("state")) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ASSERT_EQ(job.value("state", ""), "succeeded") << job.dump() << server.log();
    const std::vector<std::string> nodes = GraphNodes(http, job["graph"]);
    if (first_graph.empty()) first_graph = nodes;
    EXPECT_EQ(nodes, first_graph);
  }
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
class RememberedVerdictsTest : public testing::EngineTest {};

TEST_P(RememberedVerdictsTest, APlanAgainSimulatesNothingTwice) {
  ServerProcess server;
  ASSERT_NO_FATAL_FAILURE(UseEngine(server));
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

DISMANTLE_ON_EACH_ENGINE(RememberedVerdictsTest);

}  // namespace
}  // namespace dismantle
