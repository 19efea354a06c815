// End-to-end: a plan's cancel and time limit hold while its scene's contact geometry is
// prepared. A closed torus of 48,000 triangles takes about 8 s to decompose into convex pieces on
// this machine; before, a plan on it ran the whole decomposition whatever its budget (33 s after
// a cancel on a 200k-triangle torus, and SIGTERM waited for it).

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <thread>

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
using testing::ServerProcess;
using testing::WaitForJob;
using Clock = std::chrono::steady_clock;

// A closed torus (major radius 0.1 m, minor 0.03 m) of 2 nu nv triangles, as OBJ.
std::string TorusObj(int nu, int nv) {
  std::string obj;
  char line[96];
  for (int i = 0; i < nu; ++i) {
    const double u = 2 * M_PI * i / nu;
    for (int j = 0; j < nv; ++j) {
      const double v = 2 * M_PI * j / nv;
      const double rho = 0.1 + 0.03 * std::cos(v);
      std::snprintf(line, sizeof(line), "v %.6f %.6f %.6f\n", rho * std::cos(u), rho * std::sin(u),
                    0.03 * std::sin(v));
      obj += line;
    }
  }
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      const int a = i * nv + j + 1, b = ((i + 1) % nu) * nv + j + 1;
      const int c = ((i + 1) % nu) * nv + (j + 1) % nv + 1, d = i * nv + (j + 1) % nv + 1;
      std::snprintf(line, sizeof(line), "f %d %d %d\nf %d %d %d\n", a, b, c, a, c, d);
      obj += line;
    }
  }
  return obj;
}

class GeometryBudgetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(server_.Start()) << server_.log();
    http_ = std::make_unique<HttpClient>(server_.port());
    HttpReply mesh =
        http_->Post("/v1/meshes?format=obj", TorusObj(200, 120), {"Content-Type: model/obj"});
    ASSERT_EQ(mesh.status, 201) << mesh.body;
    const json scene{{"name", "a torus of 48,000 triangles"},
                     {"bodies",
                      {{{"id", 1},
                        {"shape", {{"type", "mesh"}, {"mesh", Body(mesh)["id"]}}},
                        {"density", 500},
                        {"pose", {{"position", {0, 0, 0.0301}}}}}}}};
    HttpReply created = http_->Post("/v1/scenes", scene.dump());
    ASSERT_EQ(created.status, 201) << created.body;
    plans_ = "/v1/scenes/" + Body(created)["id"].get<std::string>() + "/plans";
  }
  ServerProcess server_;
  std::unique_ptr<HttpClient> http_;
  std::string plans_;
};

// A time limit of 1 s ends the plan during the decomposition: failed, with the reason.
TEST_F(GeometryBudgetTest, TimeLimitEndsThePlanWhileGeometryIsPrepared) {
  const auto start = Clock::now();
  HttpReply accepted = http_->Post(plans_, R"({"time_limit_s": 1})");
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const json job = WaitForJob(*http_, Body(accepted)["id"], 30);
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_EQ(job["state"], "failed") << job.dump();
  EXPECT_NE(job["error"].dump().find("time limit"), std::string::npos) << job.dump();
  EXPECT_LT(seconds, 3.0);
}

// A cancel during the decomposition ends the plan within a second, and a SIGTERM does not wait
// for it either.
TEST_F(GeometryBudgetTest, CancelAndShutdownStopTheDecomposition) {
  HttpReply accepted = http_->Post(plans_, "{}");
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const std::string id = Body(accepted)["id"];
  for (int i = 0; i < 500 && Body(http_->Get("/v1/jobs/" + id))["state"] != "running"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // well into the decomposition
  auto start = Clock::now();
  EXPECT_EQ(http_->Post("/v1/jobs/" + id + ":cancel", "").status, 202);
  const json job = WaitForJob(*http_, id, 30);
  EXPECT_EQ(job["state"], "cancelled") << job.dump();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - start).count(), 1.0);

  // Another plan, then a SIGTERM while it decomposes: the server stops promptly.
  accepted = http_->Post(plans_, "{}");
  ASSERT_EQ(accepted.status, 202) << accepted.body;
  const std::string second = Body(accepted)["id"];
  for (int i = 0; i < 500 && Body(http_->Get("/v1/jobs/" + second))["state"] != "running"; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  http_.reset();  // no idle keep-alive connection for the server to wait out
  start = Clock::now();
  EXPECT_EQ(server_.Stop(), 0) << server_.log();
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - start).count(), 2.0) << server_.log();
}

}  // namespace
}  // namespace dismantle
