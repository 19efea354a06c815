// The prepared-geometry cache seen from outside, with the real `dismantle serve`: the second
// plan of a scene takes its geometry from memory, a restarted server reads it from the store,
// and deleting the scene deletes the stored geometry (counted on /metrics and in the database).

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sqlite3.h>

#include "tests/support/http_client.h"
#include "tests/support/http_testing.h"
#include "tests/support/server_process.h"

namespace dismantle {
namespace {

using nlohmann::json;
using testing::Body;
using testing::Example;
using testing::HttpClient;
using testing::ServerProcess;

// The number of stored scene_geometry rows (read-only connection), or -1.
int GeometryRows(const std::string& path) {
  sqlite3* db = nullptr;
  int rows = -1;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK) {
    sqlite3_busy_timeout(db, 5000);
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v2(db, "SELECT count(*) FROM scene_geometry", -1, &stmt, nullptr) ==
            SQLITE_OK &&
        sqlite3_step(stmt) == SQLITE_ROW) {
      rows = sqlite3_column_int(stmt, 0);
    }
    sqlite3_finalize(stmt);
  }
  sqlite3_close(db);
  return rows;
}

// The value of /metrics line `dismantle_geometry_requests_total{source="<source>"}`, or -1.
long GeometryRequests(HttpClient& http, const std::string& source) {
  const std::string text = http.Get("/metrics").body;
  const std::string name = "dismantle_geometry_requests_total{source=\"" + source + "\"} ";
  const size_t at = text.find(name);
  return at == std::string::npos ? -1 : std::stol(text.substr(at + name.size()));
}

// Plans the scene and waits for the job to end; returns its final state.
std::string PlanAndWait(HttpClient& http, const std::string& scene, const std::string& key) {
  const auto reply =
      http.Post("/v1/scenes/" + scene + "/plans", R"({"optimizations": ["C"], "threads": 1})",
                {"Content-Type: application/json", "Idempotency-Key: " + key});
  EXPECT_EQ(reply.status, 202) << reply.body;
  const std::string id = Body(reply).value("id", "");
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - start < std::chrono::seconds(60)) {
    const std::string state = Body(http.Get("/v1/jobs/" + id)).value("state", "");
    if (state != "queued" && state != "running" && !state.empty()) return state;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return "timeout";
}

TEST(GeometryCacheHttpTest, PlansShareTheGeometryAcrossPlansAndRestarts) {
  ServerProcess server;
  ASSERT_TRUE(server.Start({"--workers", "1"})) << server.log();
  std::string scene;
  {
    HttpClient http(server.port());
    const auto posted = http.Post("/v1/scenes", Example("tower.json"));
    ASSERT_EQ(posted.status, 201) << posted.body;
    scene = Body(posted).value("id", "");
    EXPECT_EQ(PlanAndWait(http, scene, "first"), "succeeded");
    EXPECT_EQ(PlanAndWait(http, scene, "second"), "succeeded");
    EXPECT_EQ(GeometryRequests(http, "build"), 1);
    EXPECT_EQ(GeometryRequests(http, "memory"), 1);
    EXPECT_EQ(GeometryRequests(http, "store"), 0);
  }
  EXPECT_EQ(GeometryRows(server.db_path()), 1);
  EXPECT_EQ(server.Stop(), 0) << server.log();

  ASSERT_TRUE(server.Start({"--workers", "1"})) << server.log();
  HttpClient http(server.port());
  EXPECT_EQ(PlanAndWait(http, scene, "third"), "succeeded");
  EXPECT_EQ(GeometryRequests(http, "build"), 0);
  EXPECT_EQ(GeometryRequests(http, "store"), 1);
  EXPECT_EQ(http.Request("DELETE", "/v1/scenes/" + scene).status, 204);
  EXPECT_EQ(GeometryRows(server.db_path()), 0);
  EXPECT_EQ(server.Stop(), 0) << server.log();
}

}  // namespace
}  // namespace dismantle
