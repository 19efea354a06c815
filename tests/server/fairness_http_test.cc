// End-to-end: one client cannot take the server's jobs or keep its storage forever. Before,
// one client could fill the queue of 100 jobs with 3600 s plans (everyone else: 429), queued
// jobs ran in arrival order whoever sent them, an Idempotency-Key was shared by every client
// and scene, meshes could never be deleted (DELETE /v1/meshes/{id}: 405) and outlived their
// scenes, and a motion job could run 600 s per body. Now jobs are counted per client (the
// token's name) with --max-jobs-per-client, a free worker takes the oldest job of the client
// with the fewest running, keys belong to their client and scene, an unused mesh can be
// deleted and a scene's last meshes go with it, and a motion job has a total budget.

#include <chrono>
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

namespace dismantle {
namespace {

using nlohmann::json;
using testing::Body;
using testing::Example;
using testing::HttpClient;
using testing::HttpReply;
using testing::ReadText;
using testing::ServerProcess;
using testing::WaitForJob;

using Clock = std::chrono::steady_clock;

// About 4 s of simulation on one thread: running while the test looks. Plan `i` has stability
// options of its own, so that no two plans share their checks (remembered verdicts, and tasks on
// PostgreSQL, would make them end together).
std::string SlowPlan(int i) {
  return R"({"optimizations": [], "threads": 1, "stability": {"simulated_time": )" +
         std::to_string(1.5 - 0.01 * i) + "}}";
}

// Creates a write token named `name` in `file`; returns its Authorization header.
std::string CreateToken(ServerProcess& server, const std::string& file, const std::string& name) {
  std::string err;
  EXPECT_EQ(server.RunOnce({"token", "create", "--file", file, "--name", name}, 30.0, &err), 0)
      << err;
  const std::string printed = ReadText(server.dir() + "/once.stdout");
  return "Authorization: Bearer " + printed.substr(0, printed.find('\n'));
}

class AsClient {
 public:
  AsClient(int port, std::string auth) : http_(port, 30.0), auth_(std::move(auth)) {}

  HttpReply Post(const std::string& target, const std::string& body, const std::string& key = "") {
    std::vector<std::string> headers = {"Content-Type: application/json", auth_};
    if (!key.empty()) headers.push_back("Idempotency-Key: " + key);
    return http_.Request("POST", target, body, headers);
  }
  json Get(const std::string& target) { return Body(http_.Request("GET", target, "", {auth_})); }
  // The job once it is final (or as it is after `timeout_s`).
  json Wait(const std::string& id, double timeout_s = 120.0) {
    const auto end =
        Clock::now() + std::chrono::duration<double>(timeout_s * testing::kSanitizerFactor);
    json job;
    do {
      job = Get("/v1/jobs/" + id);
      const std::string state = job.value("state", "");
      if (state != "queued" && state != "running") break;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    } while (Clock::now() < end);
    return job;
  }

 private:
  HttpClient http_;
  std::string auth_;
};

// On either store: the limits are counted and the fair order is kept by the store's claim (one
// SQL statement on PostgreSQL, where several servers share them).
class FairnessTest : public testing::EngineTest {
 protected:
  void SetUp() override { UseEngine(server_); }
  ServerProcess server_;
};
DISMANTLE_ON_EACH_ENGINE(FairnessTest);

TEST_P(FairnessTest, JobsAreCountedAndClaimedPerClient) {
  ServerProcess& server = server_;
  const std::string file = server.dir() + "/tokens";
  ASSERT_TRUE(server.Start({"--auth-token-file", file})) << server.log();
  ASSERT_EQ(server.Stop(), 0);
  const std::string alice_auth = CreateToken(server, file, "alice");
  const std::string bob_auth = CreateToken(server, file, "bob");
  ASSERT_TRUE(
      server.Start({"--auth-token-file", file, "--workers", "2", "--max-jobs-per-client", "3"}))
      << server.log();
  AsClient alice(server.port(), alice_auth), bob(server.port(), bob_auth);
  const HttpReply scene = alice.Post("/v1/scenes", Example("experiment3.json"));
  ASSERT_EQ(scene.status, 201) << scene.body;
  const std::string plans = "/v1/scenes/" + Body(scene)["id"].get<std::string>() + "/plans";

  // Alice's quota: three live jobs; the fourth is refused, naming the limit.
  std::vector<std::string> mine;
  for (int i = 0; i < 3; ++i) {
    const HttpReply r = alice.Post(plans, SlowPlan(i));
    ASSERT_EQ(r.status, 202) << r.body;
    mine.push_back(Body(r)["id"]);
  }
  const HttpReply over = alice.Post(plans, SlowPlan(3));
  EXPECT_EQ(over.status, 429) << over.body;
  EXPECT_NE(over.body.find("per client"), std::string::npos) << over.body;
  // Bob is another client: his plan is accepted, and it runs before Alice's third, older one,
  // as soon as a worker is free (Alice has one running then, Bob none). Alice cancels her second
  // plan to free one: plans that end by themselves may end together (on PostgreSQL their checks
  // share one task queue), and two workers free at once start both in either order.
  const HttpReply theirs = bob.Post(plans, SlowPlan(4));
  ASSERT_EQ(theirs.status, 202) << theirs.body;
  const std::string bobs = Body(theirs)["id"];
  const HttpReply cancel = alice.Post("/v1/jobs/" + mine[1] + ":cancel", "");
  EXPECT_TRUE(cancel.status == 202 || cancel.status == 200) << cancel.status << cancel.body;
  const json bob_job = bob.Wait(bobs);
  EXPECT_EQ(bob_job["state"], "succeeded") << bob_job.dump();
  const json third = alice.Wait(mine[2]);
  EXPECT_EQ(third["state"], "succeeded") << third.dump();
  EXPECT_LT(bob_job["started_at"].get<std::string>(), third["started_at"].get<std::string>())
      << "Bob's job waited behind Alice's";
  // Once Alice's jobs ended, her quota is free again.
  for (const std::string& id : mine)
    alice.Wait(id);
  EXPECT_EQ(alice.Post(plans, R"({"threads": 1})").status, 202);
}

TEST_P(FairnessTest, AnIdempotencyKeyBelongsToItsClientAndScene) {
  ServerProcess& server = server_;
  const std::string file = server.dir() + "/tokens";
  ASSERT_TRUE(server.Start({"--auth-token-file", file})) << server.log();
  ASSERT_EQ(server.Stop(), 0);
  const std::string alice_auth = CreateToken(server, file, "alice");
  const std::string bob_auth = CreateToken(server, file, "bob");
  ASSERT_TRUE(server.Start({"--auth-token-file", file})) << server.log();
  AsClient alice(server.port(), alice_auth), bob(server.port(), bob_auth);
  std::vector<std::string> plans;
  for (const char* example : {"tower.json", "overhang.json"}) {
    const HttpReply scene = alice.Post("/v1/scenes", Example(example));
    ASSERT_EQ(scene.status, 201) << scene.body;
    plans.push_back("/v1/scenes/" + Body(scene)["id"].get<std::string>() + "/plans");
  }
  const std::string body = R"({"threads": 1})";
  const HttpReply first = alice.Post(plans[0], body, "nightly");
  ASSERT_EQ(first.status, 202) << first.body;
  const std::string id = Body(first)["id"];
  // The same client, scene and key: the same job.
  const HttpReply again = alice.Post(plans[0], body, "nightly");
  EXPECT_EQ(Body(again)["id"], id);
  // Another client with the same key gets a job of its own, not Alice's.
  const HttpReply other_client = bob.Post(plans[0], body, "nightly");
  ASSERT_EQ(other_client.status, 202) << other_client.body;
  EXPECT_NE(Body(other_client)["id"], id);
  // The same key on another scene is another job.
  const HttpReply other_scene = alice.Post(plans[1], body, "nightly");
  ASSERT_EQ(other_scene.status, 202) << other_scene.body;
  EXPECT_NE(Body(other_scene)["id"], id);
  EXPECT_NE(Body(other_scene)["id"], Body(other_client)["id"]);
}

TEST_P(FairnessTest, MeshesCanBeDeletedAndGoWithTheirLastScene) {
  ServerProcess& server = server_;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port());
  const std::vector<std::string> obj = {"Content-Type: model/obj"};
  const HttpReply up = http.Request("POST", "/v1/meshes?format=obj", testing::kCubeObj, obj);
  ASSERT_EQ(up.status, 201) << up.body;
  const std::string mesh = Body(up)["id"];
  const std::string scene_text = R"({"name": "mesh cube", "bodies": [{"id": 1, "shape":
      {"type": "mesh", "mesh": ")" +
                                 mesh + R"("}, "density": 500}]})";
  std::vector<std::string> scenes;
  for (int i = 0; i < 2; ++i) {
    const HttpReply s = http.Post("/v1/scenes", scene_text);
    ASSERT_EQ(s.status, 201) << s.body;
    scenes.push_back(Body(s)["id"]);
  }
  // Named by scenes: 409, saying how many.
  const HttpReply named = http.Request("DELETE", "/v1/meshes/" + mesh);
  EXPECT_EQ(named.status, 409) << named.body;
  EXPECT_NE(named.body.find("named by 2 scene(s)"), std::string::npos) << named.body;
  // The first scene goes: the mesh stays for the second; with the second, it goes too.
  EXPECT_EQ(http.Request("DELETE", "/v1/scenes/" + scenes[0]).status, 204);
  EXPECT_EQ(http.Get("/v1/meshes/" + mesh).status, 200);
  EXPECT_EQ(http.Request("DELETE", "/v1/scenes/" + scenes[1]).status, 204);
  EXPECT_EQ(http.Get("/v1/meshes/" + mesh).status, 404);
  // A mesh no scene names is deleted on request, once.
  const HttpReply again = http.Request("POST", "/v1/meshes?format=obj", testing::kCubeObj, obj);
  ASSERT_EQ(again.status, 201) << again.body;
  EXPECT_EQ(http.Request("DELETE", "/v1/meshes/" + mesh).status, 204);
  EXPECT_EQ(http.Get("/v1/meshes/" + mesh + "/data").status, 404);
  EXPECT_EQ(http.Request("DELETE", "/v1/meshes/" + mesh).status, 404);
}

TEST_P(FairnessTest, AMotionJobHasATotalBudget) {
  ServerProcess& server = server_;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port(), 30.0);
  const HttpReply scene = http.Post(
      "/v1/scenes", ReadText(std::string(DISMANTLE_SOURCE_DIR) + "/tests/web/fixtures/crate.json"));
  ASSERT_EQ(scene.status, 201) << scene.body;
  const HttpReply plan =
      http.Post("/v1/scenes/" + Body(scene)["id"].get<std::string>() + "/plans", "{}");
  ASSERT_EQ(plan.status, 202) << plan.body;
  const json planned = WaitForJob(http, Body(plan)["id"], 60.0);
  ASSERT_EQ(planned["state"], "succeeded") << planned.dump();
  const std::string motions = "/v1/graphs/" + planned["graph"].get<std::string>() + "/motions";

  const HttpReply too_long = http.Post(motions, R"({"sequence": [1], "total_time_limit_s": 3601})");
  EXPECT_EQ(too_long.status, 422) << too_long.body;
  EXPECT_NE(too_long.body.find("/total_time_limit_s"), std::string::npos) << too_long.body;

  // The block is shut in: its RRT would search its 60 s; the job's budget is 1 s.
  const auto start = Clock::now();
  const HttpReply posted = http.Post(
      motions, R"({"sequence": [1], "time_limit_s": 60, "total_time_limit_s": 1, "threads": 1})");
  ASSERT_EQ(posted.status, 202) << posted.body;
  const json job = WaitForJob(http, Body(posted)["id"], 60.0);
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  RecordProperty("motion_budget_ms", static_cast<int>(seconds * 1000));
  EXPECT_EQ(job["state"], "failed") << job.dump();
  EXPECT_NE(job.dump().find("total_time_limit_s"), std::string::npos) << job.dump();
  EXPECT_LT(seconds, 10.0);
}

}  // namespace
}  // namespace dismantle
