// End-to-end, crash and restart (reliability.md T2, section 1.2) with the real `dismantle serve`
// on a temporary database, SQLite and PostgreSQL both: kill -9 during a plan and in a loop
// under load, SIGTERM during a plan, and a job lost in three crashes in a row; on SQLite also a
// second server on the same database. An accepted job is never lost, an Idempotency-Key keeps
// its job across restarts, and a SQLite database passes PRAGMA integrity_check after every
// crash. On PostgreSQL a killed server's job waits for its lease (2 s here) to run again.

#include <atomic>
#include <cctype>
#include <chrono>
#include <csignal>
#include <fstream>
#include <mutex>
#include <random>
#include <set>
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
#include "tests/support/sql_rows.h"
#include "tests/support/test_postgres.h"

namespace dismantle {
namespace {

using nlohmann::json;
using testing::Body;
using testing::Example;
using ::testing::HasSubstr;
using testing::HttpClient;
using testing::HttpReply;
using testing::SecondsSince;
using testing::ServerProcess;
using testing::Sql;

using Clock = std::chrono::steady_clock;

void SleepMs(int ms) {
  std::this_thread::sleep_for(std::chrono::milliseconds(ms));
}

// A plan of experiment3 (nine bodies) without optimizations: it runs for `seconds` and then
// ends truncated (time limit), long enough to be killed while it runs.
std::string SlowPlan(int seconds) {
  return R"({"optimizations": "none", "threads": 1, "time_limit_s": )" + std::to_string(seconds) +
         "}";
}
// A plan of the tower that takes a fraction of a second.
const char* kFastPlan = R"({"optimizations": ["C"], "threads": 1})";

const std::set<std::string> kStates = {"queued", "running",   "succeeded",
                                       "failed", "cancelled", "truncated"};
bool IsFinal(const std::string& s) {
  return s != "queued" && s != "running";
}

// Whether `server` was pointed at PostgreSQL (ServerProcess::UseDatabase).
bool OnPostgres(const ServerProcess& server) {
  return server.db_location() != server.db_path();
}

// The first value of `sql` (one column) in the server's database, read from outside.
std::string Value(const ServerProcess& server, const std::string& sql) {
  if (OnPostgres(server)) {
    Result<std::string> value = testing::PostgresQuery(server.db_location(), sql);
    return value ? *value : "error: " + value.error().ToString();
  }
  const auto rows = Sql(server.db_path(), sql);
  return rows.empty() ? "" : rows[0];
}

// "ok" when the database is intact: PRAGMA integrity_check on SQLite; on PostgreSQL, which
// keeps its own files intact, that the jobs can be read.
std::string IntegrityCheck(const ServerProcess& server) {
  if (OnPostgres(server))
    return Value(server, "SELECT CASE WHEN count(*) >= 0 THEN 'ok' END FROM jobs");
  const auto rows = Sql(server.db_path(), "PRAGMA integrity_check");
  std::string out;
  for (const std::string& r : rows)
    out += (out.empty() ? "" : "\n") + r;
  return out;
}

// Polls a job until `done(job)` or `timeout_s` passes; returns the last job seen.
template <class Pred>
json PollJob(HttpClient& http, const std::string& id, double timeout_s, Pred done) {
  const auto start = Clock::now();
  json job;
  while (SecondsSince(start) < timeout_s) {
    job = Body(http.Get("/v1/jobs/" + id));
    if (job.is_object() && done(job)) return job;
    SleepMs(20);
  }
  return job;
}

json WaitFinal(HttpClient& http, const std::string& id, double timeout_s) {
  return PollJob(http, id, timeout_s, [](const json& j) {
    return IsFinal(j.value("state", "queued"));
  });
}

// Waits until a worker has claimed the job for its attempt `attempt` (the claim is durable).
json WaitRunning(HttpClient& http, const std::string& id, int attempt, double timeout_s) {
  return PollJob(http, id, timeout_s, [attempt](const json& j) {
    return j.value("state", "") == "running" && j.value("attempts", 0) == attempt;
  });
}

// Starts the server and waits for /healthz; returns the seconds from exec to the first 200.
double StartHealthy(ServerProcess& server, const std::vector<std::string>& args) {
  const auto start = Clock::now();
  if (!server.Start(args)) {
    ADD_FAILURE() << "server did not start:\n" << server.log();
    return 1e9;
  }
  HttpClient http(server.port(), 2.0);
  while (SecondsSince(start) < 30) {
    if (http.Get("/healthz").status == 200) return SecondsSince(start);
    SleepMs(5);
  }
  ADD_FAILURE() << "no /healthz 200";
  return 1e9;
}

std::string PostScene(HttpClient& http, const std::string& file) {
  const HttpReply r = http.Post("/v1/scenes", Example(file));
  EXPECT_EQ(r.status, 201) << r.body;
  return Body(r).value("id", "");
}

HttpReply PostPlan(HttpClient& http, const std::string& scene, const std::string& body,
                   const std::string& key) {
  return http.Post("/v1/scenes/" + scene + "/plans", body,
                   {"Content-Type: application/json", "Idempotency-Key: " + key});
}

class CrashRestartTest : public testing::EngineTest {
 protected:
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(UseEngine(server_));
    // A killed server's job is claimed again when its lease runs out (PostgreSQL).
    if (postgres()) one_worker_.insert(one_worker_.end(), {"--lease", "2"});
  }
  ServerProcess server_;
  std::vector<std::string> one_worker_ = {"--workers", "1"};
};

// kill -9 while a plan runs: after the restart every accepted job is there, the same keys give
// the same jobs, the interrupted job runs again and finishes, and the database is intact.
TEST_P(CrashRestartTest, KillDuringARunningPlanLosesNoAcceptedJob) {
  ServerProcess& server = server_;
  StartHealthy(server, one_worker_);
  HttpClient http(server.port());
  const std::string slow_scene = PostScene(http, "experiment3.json");
  const std::string fast_scene = PostScene(http, "tower.json");
  struct Submitted {
    std::string scene, body, key, id;
  };
  std::vector<Submitted> jobs = {{slow_scene, SlowPlan(3), "slow", ""}};
  for (int i = 0; i < 3; ++i)
    jobs.push_back({fast_scene, kFastPlan, "fast-" + std::to_string(i), ""});
  for (Submitted& s : jobs) {
    const HttpReply r = PostPlan(http, s.scene, s.body, s.key);
    ASSERT_EQ(r.status, 202) << r.body;
    s.id = Body(r)["id"];
  }
  const json running = WaitRunning(http, jobs[0].id, 1, 30);
  ASSERT_EQ(running.value("state", ""), "running") << running.dump();
  SleepMs(200);
  EXPECT_EQ(server.Stop(SIGKILL), 128 + SIGKILL);

  // Down: the database is intact and still says running for the lost attempt.
  EXPECT_EQ(IntegrityCheck(server), "ok");
  EXPECT_EQ(
      Value(server, "SELECT state || '|' || attempts FROM jobs WHERE id = '" + jobs[0].id + "'"),
      "running|1");
  EXPECT_EQ(Value(server, "SELECT count(*) FROM jobs"), "4");

  EXPECT_LT(StartHealthy(server, one_worker_), 5.0);
  HttpClient again(server.port());
  for (const Submitted& s : jobs) {
    SCOPED_TRACE(s.key);
    const json job = Body(again.Get("/v1/jobs/" + s.id));
    ASSERT_TRUE(kStates.count(job.value("state", ""))) << job.dump();
    const HttpReply retry = PostPlan(again, s.scene, s.body, s.key);
    EXPECT_EQ(retry.status, 202) << retry.body;
    EXPECT_EQ(Body(retry).value("id", ""), s.id);
  }
  // The interrupted job runs again (attempt 2) and finishes; the others succeed.
  const json slow = WaitFinal(again, jobs[0].id, 90);
  EXPECT_EQ(slow.value("attempts", 0), 2) << slow.dump();
  if (slow.value("state", "") == "failed") {
    EXPECT_TRUE(slow["error"].is_object()) << slow.dump();
  } else {
    EXPECT_THAT(slow.value("state", ""), ::testing::AnyOf("succeeded", "truncated")) << slow.dump();
    EXPECT_TRUE(slow["graph"].is_string()) << slow.dump();
  }
  for (size_t i = 1; i < jobs.size(); ++i) {
    const json job = WaitFinal(again, jobs[i].id, 60);
    EXPECT_EQ(job.value("state", ""), "succeeded") << job.dump();
    EXPECT_EQ(job.value("attempts", 0), 1) << job.dump();
  }
  EXPECT_EQ(Body(again.Get("/v1/jobs?page_size=100"))["items"].size(), 4u);
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.log();
  EXPECT_EQ(IntegrityCheck(server), "ok");
}

// Eight kill -9 at pseudo-random moments while a client uploads scenes and submits plans:
// after each restart every acknowledged scene and job is there in a valid state, finished plans
// have their whole graph, keys keep their jobs, /healthz answers within 5 s of exec, and the
// database passes integrity_check.
TEST_P(CrashRestartTest, KillLoopUnderLoadLosesNothingAcknowledged) {
  constexpr int kKills = 8;
  ServerProcess& server = server_;
  StartHealthy(server, one_worker_);
  std::string tower, slow_scene;
  {
    HttpClient http(server.port());
    tower = PostScene(http, "tower.json");
    slow_scene = PostScene(http, "experiment3.json");
  }
  struct Job {
    std::string scene, body, key, id;
  };
  std::mutex mu;
  std::vector<std::string> scenes = {tower, slow_scene};
  std::vector<Job> jobs;
  std::atomic<int> port{server.port()};
  std::atomic<bool> stop{false};
  std::atomic<int> refused{0};

  std::thread client([&] {
    std::mt19937 rng(20261213);
    for (int n = 0; !stop.load(); ++n) {
      const int p = port.load();
      if (p == 0) {
        SleepMs(2);
        continue;
      }
      HttpClient http(p, 3.0);
      if (n % 3 == 0) {
        const HttpReply r = http.Post("/v1/scenes", Example("tower.json"));
        if (r.status == 201) {
          std::lock_guard<std::mutex> lock(mu);
          scenes.push_back(Body(r)["id"]);
        } else if (r.status == 0) {
          ++refused;
        }
      }
      Job job;
      {
        std::lock_guard<std::mutex> lock(mu);
        job.scene = n % 4 == 0 ? slow_scene : scenes[rng() % scenes.size()];
      }
      job.body = job.scene == slow_scene ? SlowPlan(1) : kFastPlan;
      job.key = "loop-" + std::to_string(n);
      const HttpReply r = PostPlan(http, job.scene, job.body, job.key);
      if (r.status == 202) {
        job.id = Body(r)["id"];
        std::lock_guard<std::mutex> lock(mu);
        jobs.push_back(job);
      } else if (r.status == 0) {
        ++refused;
      }
      SleepMs(15);
    }
  });

  std::mt19937 rng(424242);
  std::uniform_int_distribution<int> delay(20, 1500);
  for (int kill = 0; kill < kKills; ++kill) {
    SCOPED_TRACE("kill " + std::to_string(kill));
    SleepMs(delay(rng));
    port = 0;
    ASSERT_EQ(server.Stop(SIGKILL), 128 + SIGKILL);
    EXPECT_EQ(IntegrityCheck(server), "ok");
    const double up = StartHealthy(server, one_worker_);
    EXPECT_LT(up, 5.0) << "from exec to /healthz 200";

    std::vector<std::string> scene_ids;
    std::vector<Job> job_list;
    {
      std::lock_guard<std::mutex> lock(mu);
      scene_ids = scenes;
      job_list = jobs;
    }
    HttpClient http(server.port());
    for (const std::string& id : scene_ids)
      ASSERT_EQ(http.Get("/v1/scenes/" + id).status, 200) << "scene " << id << " lost";
    for (const Job& j : job_list) {
      const HttpReply r = http.Get("/v1/jobs/" + j.id);
      ASSERT_EQ(r.status, 200) << "job " << j.id << " (" << j.key << ") lost";
      const json job = Body(r);
      const std::string state = job.value("state", "");
      ASSERT_TRUE(kStates.count(state)) << job.dump();
      EXPECT_LE(job.value("attempts", 0), 3) << job.dump();
      if (state == "failed") {
        EXPECT_TRUE(job["error"].is_object()) << job.dump();
      }
      if (state == "succeeded") {
        // A finished plan has its whole graph: one node per stable configuration.
        ASSERT_TRUE(job["graph"].is_string()) << job.dump();
        const json graph = Body(http.Get("/v1/graphs/" + job["graph"].get<std::string>()));
        EXPECT_EQ(graph["nodes"], job["summary"]["stable_configurations"]) << graph.dump();
      }
    }
    // The latest keys, retried, give the same jobs.
    for (size_t i = job_list.size() > 3 ? job_list.size() - 3 : 0; i < job_list.size(); ++i) {
      const Job& j = job_list[i];
      const HttpReply retry = PostPlan(http, j.scene, j.body, j.key);
      EXPECT_EQ(retry.status, 202) << retry.body;
      EXPECT_EQ(Body(retry).value("id", ""), j.id) << j.key;
    }
    port = server.port();
  }
  stop = true;
  client.join();
  size_t recorded = 0;
  {
    std::lock_guard<std::mutex> lock(mu);
    recorded = jobs.size();
  }
  RecordProperty("acknowledged_jobs", static_cast<int>(recorded));
  EXPECT_GT(recorded, 10u) << "the client hardly got through";
  EXPECT_EQ(server.Stop(SIGKILL), 128 + SIGKILL);
  EXPECT_EQ(IntegrityCheck(server), "ok");
  const std::string count = Value(server, "SELECT count(*) FROM jobs");
  ASSERT_FALSE(count.empty());
  ASSERT_TRUE(std::isdigit(static_cast<unsigned char>(count[0]))) << count;
  EXPECT_GE(std::stoul(count), recorded);
  // No state outside the state machine, even in the rows of the dead process.
  EXPECT_EQ(Value(server,
                  "SELECT count(*) FROM jobs WHERE state NOT IN ('queued', 'running', "
                  "'succeeded', 'failed', 'cancelled', 'truncated')"),
            "0");
}

// A second server on the same database refuses to start, quickly, naming the lock; the first
// keeps serving.
// (SQLite only: on PostgreSQL several servers share one database.)
TEST(SqliteLockTest, SecondServerOnTheSameDatabaseRefusesToStart) {
  ServerProcess server;
  StartHealthy(server, {"--workers", "1"});
  std::string err;
  const auto start = Clock::now();
  const int code = server.RunOnce(
      {"serve", "--port", "0", "--db", server.db_path(), "--log-level", "warn"}, 15, &err);
  EXPECT_LT(SecondsSince(start), 5.0);
  EXPECT_NE(code, 0);
  EXPECT_NE(code, -2) << "still running after 15 s";
  EXPECT_THAT(err, HasSubstr("lock")) << err;
  HttpClient http(server.port());
  EXPECT_EQ(http.Get("/healthz").status, 200);
  EXPECT_EQ(http.Post("/v1/scenes", Example("tower.json")).status, 201);
}

// SIGTERM while a plan runs, with an idle keep-alive client connected: exit 0 within 10 s
// (httplib drains idle connections for up to the 5 s keep-alive timeout before the workers
// stop), the job is queued again (not failed, not lost, not finished), and after a restart it
// runs to the end.
TEST_P(CrashRestartTest, SigtermRequeuesTheRunningPlanWhichCompletesAfterRestart) {
  ServerProcess& server = server_;
  StartHealthy(server, one_worker_);
  HttpClient http(server.port());
  const std::string scene = PostScene(http, "experiment3.json");
  // Longer than the drain, so that the shutdown, not the time limit, ends this attempt.
  const HttpReply accepted = PostPlan(http, scene, SlowPlan(10), "term");
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const std::string id = Body(accepted)["id"];
  ASSERT_EQ(WaitRunning(http, id, 1, 30).value("state", ""), "running");
  const auto start = Clock::now();
  EXPECT_EQ(server.Stop(SIGTERM, 30), 0) << server.log();
  const double stop_s = SecondsSince(start);
  RecordProperty("sigterm_exit_ms", static_cast<int>(stop_s * 1000));
  EXPECT_LT(stop_s, 10.0);
  EXPECT_EQ(IntegrityCheck(server), "ok");
  EXPECT_EQ(Value(server, "SELECT state || '|' || attempts FROM jobs WHERE id = '" + id + "'"),
            "queued|0")
      << "a graceful requeue gives the attempt back";

  StartHealthy(server, one_worker_);
  HttpClient again(server.port());
  const json job = WaitFinal(again, id, 90);
  EXPECT_THAT(job.value("state", ""), ::testing::AnyOf("succeeded", "truncated")) << job.dump();
  EXPECT_EQ(job.value("attempts", 0), 1) << job.dump();
  EXPECT_TRUE(job["graph"].is_string()) << job.dump();
  EXPECT_TRUE(job["error"].is_null()) << job.dump();
  EXPECT_EQ(server.Stop(SIGTERM), 0);
}

// A job that was running during three crashes in a row is failed at the next start with a
// worker-lost problem (max_attempts = 3: no poison-pill loop), and the server serves on.
TEST_P(CrashRestartTest, JobLostInThreeCrashesEndsFailed) {
  ServerProcess& server = server_;
  StartHealthy(server, one_worker_);
  std::string id, scene;
  {
    HttpClient http(server.port());
    scene = PostScene(http, "experiment3.json");
    const HttpReply accepted = PostPlan(http, scene, SlowPlan(120), "poison");
    ASSERT_EQ(accepted.status, 202) << accepted.body;
    id = Body(accepted)["id"];
  }
  for (int attempt = 1; attempt <= 3; ++attempt) {
    SCOPED_TRACE("attempt " + std::to_string(attempt));
    if (attempt > 1) StartHealthy(server, one_worker_);
    HttpClient http(server.port());
    const json job = WaitRunning(http, id, attempt, 30);
    ASSERT_EQ(job.value("state", ""), "running") << job.dump();
    ASSERT_EQ(server.Stop(SIGKILL), 128 + SIGKILL);
    EXPECT_EQ(IntegrityCheck(server), "ok");
  }
  StartHealthy(server, one_worker_);
  HttpClient http(server.port());
  // At the start on SQLite; on PostgreSQL when the dead server's lease runs out.
  const json job = WaitFinal(http, id, 30);
  EXPECT_EQ(job.value("state", ""), "failed") << job.dump();
  EXPECT_EQ(job.value("attempts", 0), 3) << job.dump();
  ASSERT_TRUE(job["error"].is_object()) << job.dump();
  EXPECT_EQ(job["error"].value("type", ""), "urn:dismantle:problem:worker-lost") << job.dump();
  EXPECT_FALSE(job["finished_at"].is_null()) << job.dump();
  EXPECT_TRUE(job["graph"].is_null());
  // The same key returns the failed job; new work is accepted and runs.
  const HttpReply retry = PostPlan(http, scene, SlowPlan(120), "poison");
  EXPECT_EQ(Body(retry).value("id", ""), id);
  const std::string tower = PostScene(http, "tower.json");
  const HttpReply fresh = PostPlan(http, tower, kFastPlan, "after-poison");
  ASSERT_EQ(fresh.status, 202) << fresh.body;
  EXPECT_EQ(WaitFinal(http, Body(fresh)["id"], 60).value("state", ""), "succeeded");
  EXPECT_EQ(server.Stop(SIGTERM), 0);
  EXPECT_EQ(IntegrityCheck(server), "ok");
}

DISMANTLE_ON_EACH_ENGINE(CrashRestartTest);

}  // namespace
}  // namespace dismantle
