// End-to-end: the README's curl session against the real `dismantle serve` on port 0 with a
// temporary database: upload a mesh and a scene, add demonstrations, plan, watch the events,
// read the graph, page nodes and sequences, run the queries, delete.

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <thread>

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
using testing::kCubeObj;
using testing::ReadText;
using testing::ServerProcess;
using testing::WaitForJob;

// The session runs on either store: a SQLite file, or a new database on the tests' PostgreSQL.
class ApiSessionTest : public testing::EngineTest {
 protected:
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(UseEngine(server_));
    ASSERT_TRUE(server_.Start()) << server_.log();
  }
  ServerProcess server_;
};
DISMANTLE_ON_EACH_ENGINE(ApiSessionTest);

// Meshes are content-addressed: the same bytes give the same id, 201 then 200.
TEST_P(ApiSessionTest, MeshUploadIsContentAddressed) {
  HttpClient http(server_.port());
  HttpReply first = http.Post("/v1/meshes?format=obj", kCubeObj, {"Content-Type: model/obj"});
  ASSERT_EQ(first.status, 201) << first.body;
  const json mesh = Body(first);
  EXPECT_EQ(mesh["id"].get<std::string>().size(), 64u);
  EXPECT_EQ(mesh["triangles"], 12);
  EXPECT_TRUE(mesh["watertight"].get<bool>());
  EXPECT_NEAR(mesh["volume"].get<double>(), 0.001, 1e-9);
  EXPECT_EQ(first.Header("Location"), "/v1/meshes/" + mesh["id"].get<std::string>());
  HttpReply again = http.Post("/v1/meshes", kCubeObj, {"Content-Type: model/obj"});
  EXPECT_EQ(again.status, 200);
  EXPECT_EQ(Body(again)["id"], mesh["id"]);
  EXPECT_EQ(http.Get("/v1/meshes/" + mesh["id"].get<std::string>() + "/data").body, kCubeObj);

  // A scene can use it by id; the stored scene keeps the reference and computes the mass.
  const json scene = {
      {"name", "mesh cube"},
      {"bodies",
       {{{"id", 1}, {"shape", {{"type", "mesh"}, {"mesh", mesh["id"]}}}, {"density", 1000.0}}}}};
  HttpReply created = http.Post("/v1/scenes", scene.dump());
  ASSERT_EQ(created.status, 201) << created.body;
  EXPECT_NEAR(Body(created)["bodies"][0]["mass_properties"]["mass"].get<double>(), 1.0, 1e-9);

  HttpReply broken =
      http.Post("/v1/meshes?format=obj", "v 0 0 0\nf 1 2 3\n", {"Content-Type: model/obj"});
  EXPECT_EQ(broken.status, 422) << broken.body;
  EXPECT_EQ(broken.Header("Content-Type"), "application/problem+json");
}

// The whole session of the README, checked step by step.
TEST_P(ApiSessionTest, SceneDemonstrationsPlanEventsGraphQueries) {
  HttpClient http(server_.port());
  const std::string tower = Example("tower.json");
  HttpReply created = http.Post("/v1/scenes", tower);
  ASSERT_EQ(created.status, 201) << created.body;
  const json scene = Body(created);
  const std::string scene_id = scene["id"];
  EXPECT_EQ(created.Header("Location"), "/v1/scenes/" + scene_id);
  EXPECT_EQ(scene["bodies"].size(), 4u);
  EXPECT_GT(scene["bodies"][0]["mass_properties"]["mass"].get<double>(), 0.5);
  EXPECT_EQ(Body(http.Get("/v1/scenes/" + scene_id)), scene);

  // Demonstrations: one good, two bad ones named by pointer.
  HttpReply demo =
      http.Post("/v1/scenes/" + scene_id + "/demonstrations", R"({"order": [1, 2, 3, 4]})");
  ASSERT_EQ(demo.status, 201) << demo.body;
  HttpReply unknown =
      http.Post("/v1/scenes/" + scene_id + "/demonstrations", R"({"order": [1, 9]})");
  ASSERT_EQ(unknown.status, 422);
  EXPECT_EQ(Body(unknown)["errors"][0]["pointer"], "/order/1");
  HttpReply repeated =
      http.Post("/v1/scenes/" + scene_id + "/demonstrations", R"({"order": [1, 2, 1]})");
  ASSERT_EQ(repeated.status, 422);
  EXPECT_EQ(Body(repeated)["errors"][0]["pointer"], "/order/2");
  EXPECT_EQ(Body(http.Get("/v1/scenes/" + scene_id + "/demonstrations"))["items"].size(), 1u);

  // A plan: 202 with the job's Location, then the event stream to the end.
  HttpReply accepted = http.Post("/v1/scenes/" + scene_id + "/plans",
                                 R"({"optimizations": ["A", "B", "C", "D"], "threads": 2})");
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const std::string job_id = Body(accepted)["id"];
  EXPECT_EQ(accepted.Header("Location"), "/v1/jobs/" + job_id);
  const auto events = http.Events("/v1/jobs/" + job_id + "/events", "done", 60);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.front().first, "state");
  EXPECT_EQ(events.back().first, "done");
  const json done = json::parse(events.back().second);
  EXPECT_EQ(done["state"], "succeeded") << events.back().second;
  const json job = Body(http.Get("/v1/jobs/" + job_id));
  ASSERT_EQ(job["state"], "succeeded");
  ASSERT_TRUE(job["graph"].is_string());
  const std::string graph_id = job["graph"];

  // The summary equals what `dismantle plan --json` prints for the same input.
  {
    std::ofstream(server_.dir() + "/demos.json") << "[[1, 2, 3, 4]]";
    std::string err;
    ASSERT_EQ(
        server_.RunOnce({"plan", std::string(DISMANTLE_SOURCE_DIR) + "/examples/tower.json",
                         "--demos", server_.dir() + "/demos.json", "--json", "--threads", "2"},
                        120, &err),
        0)
        << err;
    json cli = json::parse(ReadText(server_.dir() + "/once.stdout"))["summary"];
    json served = job["summary"];
    cli.erase("wall_seconds");
    served.erase("wall_seconds");
    EXPECT_EQ(served, cli);
  }

  const json graph = Body(http.Get("/v1/graphs/" + graph_id));
  EXPECT_EQ(graph["root"], "0xf");
  EXPECT_EQ(graph["nodes"], graph["summary"]["stable_configurations"]);
  EXPECT_EQ(graph["summary"], job["summary"]);
  const int nodes = graph["nodes"];
  ASSERT_GT(nodes, 3);

  // Nodes, page by page: every node exactly once, layers non-decreasing.
  std::set<std::string> masks;
  std::string token;
  int pages = 0, last_level = 0;
  do {
    std::string target = "/v1/graphs/" + graph_id + "/nodes?page_size=3";
    if (!token.empty()) target += "&page_token=" + token;
    const json page = Body(http.Get(target));
    ASSERT_TRUE(page.contains("items")) << page.dump();
    for (const json& node : page["items"]) {
      EXPECT_TRUE(masks.insert(node["mask"].get<std::string>()).second);
      EXPECT_GE(node["level"].get<int>(), last_level);
      last_level = node["level"];
      EXPECT_TRUE(node.contains("x") && node.contains("y"));
    }
    token = page.value("next_page_token", "");
    ++pages;
  } while (!token.empty() && pages < 100);
  EXPECT_EQ(static_cast<int>(masks.size()), nodes);
  EXPECT_EQ(pages, (nodes + 2) / 3);

  // One node: children and parents are consistent.
  const json root = Body(http.Get("/v1/graphs/" + graph_id + "/nodes/0xf"));
  EXPECT_EQ(root["sequences"], graph["summary"]["sequences"]);
  EXPECT_TRUE(root["parents"].empty());
  ASSERT_FALSE(root["children"].empty());
  const json child = root["children"][0];
  const json back =
      Body(http.Get("/v1/graphs/" + graph_id + "/nodes/" + child["mask"].get<std::string>()));
  ASSERT_FALSE(back["parents"].empty());
  EXPECT_EQ(back["parents"][0]["mask"], "0xf");
  EXPECT_EQ(back["parents"][0]["added"], child["removed"]);
  EXPECT_EQ(http.Get("/v1/graphs/" + graph_id + "/nodes/15").status, 200);  // decimal mask
  EXPECT_EQ(http.Get("/v1/graphs/" + graph_id + "/nodes/0x10").status, 404);

  // Sequences: the total, pages that add up, each a permutation of the four ids.
  const json first = Body(http.Get("/v1/graphs/" + graph_id + "/sequences?page_size=2"));
  EXPECT_EQ(first["total"], graph["summary"]["sequences"]);
  std::set<std::vector<int>> all;
  for (const json& s : first["items"])
    all.insert(s.get<std::vector<int>>());
  std::string next = first.value("next_page_token", "");
  while (!next.empty()) {
    const json page =
        Body(http.Get("/v1/graphs/" + graph_id + "/sequences?page_size=2&page_token=" + next));
    for (const json& s : page["items"])
      all.insert(s.get<std::vector<int>>());
    next = page.value("next_page_token", "");
  }
  EXPECT_EQ(std::to_string(all.size()), graph["summary"]["sequences"].get<std::string>());
  for (std::vector<int> s : all) {
    std::sort(s.begin(), s.end());
    EXPECT_EQ(s, (std::vector<int>{1, 2, 3, 4}));
  }
  // Constrained: only sequences that remove 4 before 1.
  const json constrained =
      Body(http.Get("/v1/graphs/" + graph_id + "/sequences?before=4:1&page_size=100"));
  for (const json& s : constrained["items"]) {
    const auto v = s.get<std::vector<int>>();
    EXPECT_LT(std::find(v.begin(), v.end(), 4) - v.begin(),
              std::find(v.begin(), v.end(), 1) - v.begin());
  }
  EXPECT_FALSE(constrained.contains("total"));

  // Queries.
  const std::string queries = "/v1/graphs/" + graph_id + "/queries";
  const json extract = Body(http.Post(queries, R"({"type": "extract", "body": 1})"));
  EXPECT_TRUE(extract["found"].get<bool>()) << extract.dump();
  EXPECT_EQ(extract["path"][0], "0xf");
  EXPECT_EQ(extract["path"].size(), extract["removals"].size() + 1);
  const json path = Body(http.Post(queries, R"({"type": "path", "from": "0xf", "to": "0x1"})"));
  EXPECT_TRUE(path["found"].get<bool>()) << path.dump();
  EXPECT_EQ(path["path"].back(), "0x1");
  EXPECT_EQ(path["removed"].size(), 3u);
  const json ordered = Body(http.Post(queries, R"({"type": "constrained", "before": [[4, 3]]})"));
  ASSERT_TRUE(ordered["found"].get<bool>()) << ordered.dump();
  const auto seq = ordered["sequence"].get<std::vector<int>>();
  EXPECT_LT(std::find(seq.begin(), seq.end(), 4), std::find(seq.begin(), seq.end(), 3));
  HttpReply bad_query = http.Post(queries, R"({"type": "extract", "body": 99})");
  EXPECT_EQ(bad_query.status, 422);
  EXPECT_EQ(Body(bad_query)["errors"][0]["pointer"], "/body");
  HttpReply bad_type = http.Post(queries, R"({"type": "teleport"})");
  EXPECT_EQ(Body(bad_type)["errors"][0]["pointer"], "/type");

  // The scene listing pages; deleting the scene takes its graph with it.
  ASSERT_EQ(http.Post("/v1/scenes", Example("overhang.json")).status, 201);
  const json page1 = Body(http.Get("/v1/scenes?page_size=1"));
  ASSERT_EQ(page1["items"].size(), 1u);
  const json page2 = Body(
      http.Get("/v1/scenes?page_size=1&page_token=" + page1["next_page_token"].get<std::string>()));
  ASSERT_EQ(page2["items"].size(), 1u);
  EXPECT_NE(page1["items"][0]["id"], page2["items"][0]["id"]);
  EXPECT_FALSE(page2.contains("next_page_token"));
  EXPECT_EQ(http.Request("DELETE", "/v1/scenes/" + scene_id).status, 204);
  EXPECT_EQ(http.Get("/v1/scenes/" + scene_id).status, 404);
  EXPECT_EQ(http.Get("/v1/graphs/" + graph_id).status, 404);
}

// Motions for a sequence of a graph: a job whose result holds one straight removal per body,
// readable afterwards and listed under the graph; bad sequences are named by pointer.
TEST_P(ApiSessionTest, MotionJobForASequence) {
  HttpClient http(server_.port());
  const std::string scene_id = Body(http.Post("/v1/scenes", Example("tower.json")))["id"];
  const std::string plan = Body(http.Post("/v1/scenes/" + scene_id + "/plans", "{}"))["id"];
  const json planned = WaitForJob(http, plan, 120);
  ASSERT_EQ(planned["state"], "succeeded") << planned.dump();
  const std::string motions = "/v1/graphs/" + planned["graph"].get<std::string>() + "/motions";

  // Without a sequence: the graph's first one.
  HttpReply accepted = http.Post(motions, "{}");
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const json job = WaitForJob(http, Body(accepted)["id"], 120);
  ASSERT_EQ(job["state"], "succeeded") << job.dump();
  EXPECT_EQ(job["kind"], "motion");
  const json first =
      Body(http.Get(motions.substr(0, motions.size() - 8) + "/sequences?page_size=1"))["items"][0];
  EXPECT_EQ(job["request"]["sequence"], first);
  const json& result = job["result"];
  EXPECT_TRUE(result["complete"].get<bool>()) << result.dump();
  ASSERT_EQ(result["steps"].size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    const json& step = result["steps"][i];
    EXPECT_EQ(step["body"], first[i]);
    EXPECT_TRUE(step["found"].get<bool>());
    EXPECT_EQ(step["method"], "straight");
    ASSERT_GE(step["path"].size(), 2u);
    EXPECT_EQ(step["path"][0]["t"], 0.0);
  }
  // Stored: read again, and listed under the graph.
  EXPECT_EQ(Body(http.Get("/v1/jobs/" + job["id"].get<std::string>()))["result"], result);
  const json listed = Body(http.Get(motions));
  ASSERT_EQ(listed["items"].size(), 1u);
  EXPECT_EQ(listed["items"][0]["id"], job["id"]);

  // An explicit order, and bad ones.
  HttpReply explicit_order = http.Post(motions, R"({"sequence": [4, 3, 2, 1], "seed": 3})");
  ASSERT_EQ(explicit_order.status, 202) << explicit_order.body;
  EXPECT_EQ(WaitForJob(http, Body(explicit_order)["id"], 120)["result"]["steps"][0]["body"], 4);
  HttpReply bad = http.Post(motions, R"({"sequence": [4, 4, 99]})");
  ASSERT_EQ(bad.status, 422);
  EXPECT_EQ(Body(bad)["errors"][0]["pointer"], "/sequence/1");
  EXPECT_EQ(Body(bad)["errors"][1]["pointer"], "/sequence/2");
  EXPECT_EQ(Body(http.Post(motions, R"({"seed": -1})"))["errors"][0]["pointer"], "/seed");
  EXPECT_EQ(http.Post("/v1/graphs/nope/motions", "{}").status, 404);
}

// Cancel stops a running plan within a second; the job ends cancelled.
TEST_P(ApiSessionTest, CancelStopsARunningPlanWithinASecond) {
  HttpClient http(server_.port());
  HttpReply created = http.Post("/v1/scenes", Example("experiment3.json"));
  ASSERT_EQ(created.status, 201) << created.body;
  const std::string scene_id = Body(created)["id"];
  HttpReply accepted =
      http.Post("/v1/scenes/" + scene_id + "/plans", R"({"optimizations": "none", "threads": 1})");
  ASSERT_EQ(accepted.status, 202);
  const std::string job_id = Body(accepted)["id"];
  // Wait until it runs and has made progress.
  for (int i = 0; i < 500; ++i) {
    const json job = Body(http.Get("/v1/jobs/" + job_id));
    if (job["state"] == "running" && !job["progress"].is_null()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const auto start = std::chrono::steady_clock::now();
  HttpReply cancel = http.Post("/v1/jobs/" + job_id + ":cancel", "");
  EXPECT_EQ(cancel.status, 202) << cancel.body;
  const json job = WaitForJob(http, job_id, 10);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(job["state"], "cancelled") << job.dump();
  EXPECT_LT(seconds, 1.0);
  EXPECT_TRUE(job["graph"].is_null());
  // Cancelling a final job changes nothing.
  EXPECT_EQ(http.Post("/v1/jobs/" + job_id + ":cancel", "").status, 200);
}

// With the live-job limit reached, a new plan gets 429 with Retry-After; a queued job can be
// cancelled before it starts; the same Idempotency-Key returns the same job.
TEST(ApiLimitsTest, QueueLimitIdempotencyAndQueuedCancel) {
  ServerProcess server;
  ASSERT_TRUE(server.Start({"--workers", "1", "--max-live-jobs", "2"})) << server.log();
  HttpClient http(server.port());
  const std::string scene_id = Body(http.Post("/v1/scenes", Example("experiment3.json")))["id"];
  const std::string plans = "/v1/scenes/" + scene_id + "/plans";
  const std::string slow = R"({"optimizations": "none", "threads": 1})";
  HttpReply a = http.Post(plans, slow, {"Content-Type: application/json", "Idempotency-Key: k1"});
  ASSERT_EQ(a.status, 202);
  HttpReply a2 = http.Post(plans, slow, {"Content-Type: application/json", "Idempotency-Key: k1"});
  EXPECT_EQ(Body(a2)["id"], Body(a)["id"]);
  HttpReply reused = http.Post(plans, R"({"optimizations": "C"})",
                               {"Content-Type: application/json", "Idempotency-Key: k1"});
  EXPECT_EQ(reused.status, 422) << reused.body;
  HttpReply b = http.Post(plans, slow);
  ASSERT_EQ(b.status, 202);
  HttpReply c = http.Post(plans, slow);
  EXPECT_EQ(c.status, 429) << c.body;
  EXPECT_FALSE(c.Header("Retry-After").empty());
  EXPECT_EQ(c.Header("Content-Type"), "application/problem+json");
  // b waits behind a (one worker): cancelling it is immediate.
  const std::string b_id = Body(b)["id"];
  HttpReply cancel = http.Post("/v1/jobs/" + b_id + ":cancel", "");
  EXPECT_EQ(Body(cancel)["state"], "cancelled") << cancel.body;
  EXPECT_EQ(http.Post("/v1/jobs/" + Body(a)["id"].get<std::string>() + ":cancel", "").status, 202);
  EXPECT_EQ(WaitForJob(http, Body(a)["id"], 10)["state"], "cancelled");
  // Room again.
  EXPECT_EQ(http.Post(plans, R"({"optimizations": "C"})").status, 202);
}

// The plan request is validated field by field.
TEST_P(ApiSessionTest, BadPlanRequestsNameTheirFields) {
  HttpClient http(server_.port());
  const std::string scene_id = Body(http.Post("/v1/scenes", Example("tower.json")))["id"];
  const std::string plans = "/v1/scenes/" + scene_id + "/plans";
  struct Case {
    const char* body;
    const char* pointer;
  } cases[] = {
      {R"({"optimizations": ["A", "E"]})", "/optimizations"},
      {R"({"threads": 0})", "/threads"},
      {R"({"threads": 100000})", "/threads"},
      {R"({"max_configurations": -5})", "/max_configurations"},
      {R"({"time_limit_s": "soon"})", "/time_limit_s"},
      {R"({"stability": {"simulated_time": -1}})", "/stability/simulated_time"},
      {R"({"stability": {"warp": 9}})", "/stability/warp"},
      {R"({"colour": "red"})", "/colour"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.body);
    HttpReply r = http.Post(plans, c.body);
    ASSERT_EQ(r.status, 422) << r.body;
    const json problem = Body(r);
    ASSERT_FALSE(problem["errors"].empty());
    EXPECT_EQ(problem["errors"][0]["pointer"], c.pointer) << r.body;
  }
  EXPECT_EQ(http.Post("/v1/scenes/nope/plans", "{}").status, 404);
  EXPECT_EQ(http.Post(plans, "{").status, 400);
}

}  // namespace
}  // namespace dismantle
