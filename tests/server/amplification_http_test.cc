// End-to-end: a small request must not cost memory and time out of proportion. A 4 MB OBJ of
// one tetrahedron and 500,000 vertices no face uses, named by all 64 parts of one compound:
// before, every reference parsed the mesh again and the convex hulls took in the unused
// vertices, so the 9 KB scene POST took 7.4 s and 936 MB and its contacts 24 s and 2.45 GB.

#include <array>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/http_client.h"
#include "tests/support/http_testing.h"
#include "tests/support/sanitizers.h"
#include "tests/support/server_process.h"

namespace dismantle {
namespace {

using nlohmann::json;
using testing::Body;
using testing::HttpClient;
using testing::HttpReply;
using testing::ServerProcess;
using Clock = std::chrono::steady_clock;

// The server's peak resident memory so far (VmHWM), MiB.
double PeakMiB(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  return -1.0;
}

// One closed tetrahedron after `unused` vertices that no face names.
std::string StrayVerticesObj(int unused) {
  std::string obj;
  obj.reserve(static_cast<size_t>(unused) * 8 + 200);
  for (int i = 0; i < unused; ++i)
    obj += "v 1 2 3\n";
  obj += "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\n";
  const int a = unused + 1;
  for (const auto& [x, y, z] : {std::array<int, 3>{0, 2, 1}, std::array<int, 3>{0, 1, 3},
                                std::array<int, 3>{0, 3, 2}, std::array<int, 3>{1, 2, 3}}) {
    obj += "f " + std::to_string(a + x) + " " + std::to_string(a + y) + " " +
           std::to_string(a + z) + "\n";
  }
  return obj;
}

TEST(AmplificationHttpTest, OneMeshNamedBySixtyFourPartsCostsItsSizeOnce) {
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port());
  const std::string obj = StrayVerticesObj(500000);
  ASSERT_GT(obj.size(), 4000000u);
  HttpReply mesh = http.Post("/v1/meshes?format=obj", obj, {"Content-Type: model/obj"});
  ASSERT_EQ(mesh.status, 201) << mesh.body;
  EXPECT_EQ(Body(mesh)["triangles"], 4);
  EXPECT_EQ(Body(mesh)["vertices"], 4);  // the stray ones are not part of the mesh
  const double before = PeakMiB(server.pid());

  json parts = json::array();
  for (int k = 0; k < 64; ++k) {
    parts.push_back({{"shape", {{"type", "mesh"}, {"mesh", Body(mesh)["id"]}}},
                     {"pose", {{"position", {0.2 * (k % 8), 0.2 * (k / 8), 0.0}}}}});
  }
  const json scene{{"name", "one mesh, 64 parts"},
                   {"bodies",
                    {{{"id", 1},
                      {"shape", {{"type", "compound"}, {"parts", parts}}},
                      {"density", 500},
                      {"pose", {{"position", {0, 0, 0.001}}}}}}}};
  auto start = Clock::now();
  HttpReply created = http.Post("/v1/scenes", scene.dump());
  const double post_s = std::chrono::duration<double>(Clock::now() - start).count();
  ASSERT_EQ(created.status, 201) << created.body;
  const std::string id = Body(created)["id"];
  start = Clock::now();
  HttpReply contacts = http.Get("/v1/scenes/" + id + "/contacts");
  const double contacts_s = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_EQ(contacts.status, 200) << contacts.body.substr(0, 300);
  const double after = PeakMiB(server.pid());

  std::printf("scene POST %.3f s, contacts %.3f s, peak resident memory %.0f -> %.0f MiB\n", post_s,
              contacts_s, before, after);
  EXPECT_LT(post_s, 2.0 * testing::kSanitizerFactor);
  EXPECT_LT(contacts_s, 2.0 * testing::kSanitizerFactor);
  ASSERT_GT(before, 0.0);
  EXPECT_LT(after - before, 100.0 * testing::kSanitizerFactor)
      << "peak resident memory " << before << " -> " << after << " MiB";
}

// Limits hold while parsing: a 30 MB OBJ of one face with 15 million references (15 million
// triangles in a fan) is refused at that line. Before, the face was split and triangulated first
// and the triangle limit checked after: 760 MB for one upload.
TEST(AmplificationHttpTest, AHugeFaceIsRefusedBeforeItIsBuilt) {
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port());
  std::string obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf";
  obj.reserve(obj.size() + 30000000);
  for (int i = 0; i < 5000000; ++i)
    obj += " 1 2 3";
  obj += "\n";
  const double before = PeakMiB(server.pid());
  const auto start = Clock::now();
  HttpReply r = http.Post("/v1/meshes?format=obj", obj, {"Content-Type: model/obj"});
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  const double after = PeakMiB(server.pid());
  std::printf("30 MB face: %d in %.3f s, peak resident memory %.0f -> %.0f MiB\n", r.status,
              seconds, before, after);
  EXPECT_EQ(r.status, 422) << r.body.substr(0, 300);
  EXPECT_NE(r.body.find("200000 triangles"), std::string::npos) << r.body.substr(0, 300);
  EXPECT_LT(seconds, 2.0 * testing::kSanitizerFactor);
  // The body itself is held (30 MB, a copy or two); the face's 15M triangles (180 MB) are not.
  EXPECT_LT(after - before, 120.0 * testing::kSanitizerFactor);
}

// A scene of 300,000 unknown keys (4 MB) is refused with a problem document of bounded size: the
// first 100 fields listed, the rest counted. Before: a 14 MB document, one error per key.
TEST(AmplificationHttpTest, AThousandfoldBadRequestGetsABoundedProblem) {
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port());
  json scene = json::parse(testing::Example("tower.json"));
  for (int i = 0; i < 300000; ++i)
    scene["unknown_" + std::to_string(i)] = 1;
  const std::string body = scene.dump();
  ASSERT_GT(body.size(), 4000000u);
  const auto start = Clock::now();
  HttpReply r = http.Post("/v1/scenes", body);
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  std::printf("300,000 unknown keys: %d, %zu bytes of problem in %.3f s\n", r.status, r.body.size(),
              seconds);
  ASSERT_EQ(r.status, 422);
  const json problem = Body(r);
  EXPECT_EQ(problem["errors"].size(), 100u);
  EXPECT_EQ(problem["errors_omitted"], 299900);
  EXPECT_LT(r.body.size(), 20000u);
  EXPECT_LT(seconds, 3.0 * testing::kSanitizerFactor);
  // Nothing was stored.
  EXPECT_TRUE(Body(http.Get("/v1/scenes"))["items"].empty());
}

}  // namespace
}  // namespace dismantle
