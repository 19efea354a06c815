// End-to-end: a job always ends, and only crashes spend its attempts. Before, a job whose
// result could not be stored (disk full) stayed "running" forever: cancel did nothing, its
// scene could not be deleted (409) and its event stream never ended. Graceful restarts spent
// the crash budget: three SIGTERMs during a plan, then one kill -9, and the plan was failed as
// lost. The restarts run on both stores; the full database on SQLite (--max-db-size) and on
// PostgreSQL (its disk_full error, raised by triggers: a real full disk needs a mount).

#include <csignal>
#include <random>
#include <string>
#include <thread>
#include <vector>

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

// A valid OBJ (one tetrahedron) of about `bytes` bytes, different each time (meshes are
// stored by content).
std::string PaddedObj(size_t bytes, std::mt19937_64& rng) {
  std::string obj =
      "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
  static constexpr char kChars[] = "abcdefghijklmnopqrstuvwxyz0123456789";
  while (obj.size() < bytes) {
    obj += "# ";
    for (int i = 0; i < 70; ++i)
      obj += kChars[rng() % 36];
    obj += "\n";
  }
  return obj;
}

// Posts a plan on `scene` whose graph cannot be stored: it fails with the reason, and nothing
// hangs on it (its events end, cancel answers).
void ExpectAPlanThatCannotBeStoredToFail(HttpClient& http, const std::string& scene) {
  const HttpReply plan = http.Post("/v1/scenes/" + scene + "/plans", R"({"threads": 1})");
  ASSERT_EQ(plan.status, 202) << plan.body;
  const std::string id = Body(plan)["id"];
  const json job = WaitForJob(http, id, 120.0);
  EXPECT_EQ(job["state"], "failed") << job.dump();
  EXPECT_NE(job.dump().find("could not be stored"), std::string::npos) << job.dump();
  const auto events = http.Events("/v1/jobs/" + id + "/events", "end", 10.0);
  EXPECT_FALSE(events.empty());
  EXPECT_EQ(http.Post("/v1/jobs/" + id + ":cancel", "").status, 200);
}

TEST(JobDurabilityTest, AResultThatCannotBeStoredFailsTheJobAndNothingHangs) {
  ServerProcess server;
  ASSERT_TRUE(server.Start({"--max-db-size", "3000000", "--storage-reserve", "0"})) << server.log();
  HttpClient http(server.port(), 30.0);
  // Nine bodies, 511 stable subassemblies: a graph of 4.6 KB, more than the room the uploads
  // leave (less than a page).
  const HttpReply created = http.Post("/v1/scenes", Example("experiment3.json"));
  ASSERT_EQ(created.status, 201) << created.body;
  const std::string scene = Body(created)["id"];
  // Fill the database to its size limit with uploads, in ever smaller pieces.
  std::mt19937_64 rng(7);
  int refused = 0;
  for (size_t size = 256 << 10; size >= 128; size /= 4) {
    for (int i = 0; i < 200; ++i) {
      const HttpReply r =
          http.Request("POST", "/v1/meshes", PaddedObj(size, rng), {"Content-Type: model/obj"});
      if (r.status == 507) {
        ++refused;
        EXPECT_EQ(Body(r)["type"], "urn:dismantle:problem:insufficient-storage") << r.body;
        break;
      }
      ASSERT_EQ(r.status, 201) << r.body.substr(0, 300);
    }
  }
  EXPECT_GE(refused, 4);
  // The plan runs; its graph has no room. Then the scene can be deleted.
  ExpectAPlanThatCannotBeStoredToFail(http, scene);
  EXPECT_EQ(http.Request("DELETE", "/v1/scenes/" + scene).status, 204);
  EXPECT_EQ(http.Get("/healthz").status, 200);
}

// PostgreSQL's full disk (SQLSTATE 53100, raised here by triggers on the tables that take
// uploads and graphs): an upload gets 507 naming the storage, a plan whose graph cannot be
// stored fails, nothing hangs on it, and what was stored before is still there.
TEST(JobDurabilityTest, OnPostgreSQLAFullDiskRefusesWritesAndFailsTheJob) {
  const Result<std::string> url = testing::CreateTestDatabase();
  ASSERT_TRUE(url) << url.error().ToString();
  ServerProcess server;
  server.UseDatabase(*url);
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port(), 30.0);
  const HttpReply created = http.Post("/v1/scenes", Example("experiment3.json"));
  ASSERT_EQ(created.status, 201) << created.body;
  const std::string scene = Body(created)["id"];
  std::mt19937_64 rng(11);
  const HttpReply mesh =
      http.Request("POST", "/v1/meshes", PaddedObj(4096, rng), {"Content-Type: model/obj"});
  ASSERT_EQ(mesh.status, 201) << mesh.body;
  const std::string mesh_id = Body(mesh)["id"];
  ASSERT_TRUE(testing::PostgresQuery(
      *url,
      "CREATE FUNCTION disk_is_full() RETURNS trigger LANGUAGE plpgsql AS $$ BEGIN "
      "RAISE EXCEPTION 'could not extend file: No space left on device' "
      "USING ERRCODE = 'disk_full'; END $$; "
      "CREATE TRIGGER full_meshes BEFORE INSERT ON meshes FOR EACH ROW "
      "EXECUTE FUNCTION disk_is_full(); "
      "CREATE TRIGGER full_graphs BEFORE INSERT ON graphs FOR EACH ROW "
      "EXECUTE FUNCTION disk_is_full()"));
  const HttpReply refused =
      http.Request("POST", "/v1/meshes", PaddedObj(4096, rng), {"Content-Type: model/obj"});
  EXPECT_EQ(refused.status, 507) << refused.body;
  EXPECT_EQ(Body(refused).value("type", ""), "urn:dismantle:problem:insufficient-storage")
      << refused.body;
  ExpectAPlanThatCannotBeStoredToFail(http, scene);
  EXPECT_EQ(http.Get("/v1/meshes/" + mesh_id).status, 200);
  EXPECT_EQ(http.Get("/v1/scenes/" + scene).status, 200);
  EXPECT_EQ(http.Get("/readyz").status, 200);
  EXPECT_EQ(http.Request("DELETE", "/v1/scenes/" + scene).status, 204);
}

// On both stores; on PostgreSQL the killed server's lease (2 s) runs out before the job runs
// again.
class JobRestartTest : public testing::EngineTest {};

TEST_P(JobRestartTest, GracefulRestartsDoNotSpendTheCrashBudget) {
  ServerProcess server;
  ASSERT_NO_FATAL_FAILURE(UseEngine(server));
  const std::vector<std::string> args =
      postgres() ? std::vector<std::string>{"--lease", "2"} : std::vector<std::string>{};
  ASSERT_TRUE(server.Start(args)) << server.log();
  std::string id;
  {
    HttpClient http(server.port(), 30.0);
    const HttpReply created = http.Post("/v1/scenes", Example("experiment3.json"));
    ASSERT_EQ(created.status, 201) << created.body;
    // Slow enough to be running at every stop (about 4 s): no optimizations, one thread.
    const HttpReply plan =
        http.Post("/v1/scenes/" + Body(created)["id"].get<std::string>() + "/plans",
                  R"({"optimizations": [], "threads": 1})");
    ASSERT_EQ(plan.status, 202) << plan.body;
    id = Body(plan)["id"];
  }
  auto wait_running = [&] {
    HttpClient http(server.port(), 10.0);
    for (int i = 0; i < 500; ++i) {
      const json job = Body(http.Get("/v1/jobs/" + id));
      if (job.value("state", "") == "running") return job;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return json();
  };
  for (int stop = 0; stop < 3; ++stop) {
    ASSERT_EQ(wait_running().value("state", ""), "running") << "stop " << stop;
    ASSERT_EQ(server.Stop(SIGTERM), 0);
    ASSERT_TRUE(server.Start(args)) << server.log();
  }
  ASSERT_EQ(wait_running().value("state", ""), "running");
  server.Stop(SIGKILL);  // one crash: one attempt lost
  ASSERT_TRUE(server.Start(args)) << server.log();
  HttpClient http(server.port(), 30.0);
  const json job = WaitForJob(http, id, 300.0);
  EXPECT_EQ(job["state"], "succeeded") << job.dump();
  EXPECT_LE(job.value("attempts", 0), 2) << job.dump();
}

DISMANTLE_ON_EACH_ENGINE(JobRestartTest);

}  // namespace
}  // namespace dismantle
