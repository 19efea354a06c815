// Every request example of api/openapi.json is accepted by the real server: meshes, scenes,
// demonstrations and plans are created, and the query examples answer on a finished graph.

#include <chrono>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/http_client.h"
#include "tests/support/server_process.h"

namespace dismantle {
namespace {

using nlohmann::json;
using testing::HttpClient;
using testing::HttpReply;
using testing::ServerProcess;

json Document() {
  std::ifstream in(std::string(DISMANTLE_SOURCE_DIR) + "/api/openapi.json");
  std::ostringstream text;
  text << in.rdbuf();
  return json::parse(text.str());
}

// (content type, example body text) of every example of an operation's request body.
std::vector<std::pair<std::string, std::string>> Examples(const json& doc, const std::string& path,
                                                          const std::string& method) {
  std::vector<std::pair<std::string, std::string>> out;
  const json& op = doc["paths"][path][method];
  if (!op.contains("requestBody")) return out;
  for (const auto& [type, media] : op["requestBody"]["content"].items()) {
    if (!media.contains("examples")) continue;
    for (const auto& [name, example] : media["examples"].items()) {
      const json& value = example["value"];
      out.emplace_back(type, value.is_string() ? value.get<std::string>() : value.dump());
    }
  }
  return out;
}

TEST(OpenApiExamplesTest, EveryRequestExampleIsAccepted) {
  const json doc = Document();
  ServerProcess server;
  ASSERT_TRUE(server.Start()) << server.log();
  HttpClient http(server.port());

  const auto meshes = Examples(doc, "/v1/meshes", "post");
  ASSERT_FALSE(meshes.empty());
  for (const auto& [type, body] : meshes) {
    HttpReply r = http.Post("/v1/meshes", body, {"Content-Type: " + type});
    EXPECT_TRUE(r.status == 201 || r.status == 200) << type << ": " << r.body;
  }

  std::string tower_id;
  const auto scenes = Examples(doc, "/v1/scenes", "post");
  ASSERT_GE(scenes.size(), 1u);
  for (const auto& [type, body] : scenes) {
    HttpReply r = http.Post("/v1/scenes", body, {"Content-Type: " + type});
    ASSERT_EQ(r.status, 201) << body << "\n" << r.body;
    const json scene = json::parse(r.body);
    if (tower_id.empty() && scene["bodies"].size() == 4) tower_id = scene["id"];
  }
  ASSERT_FALSE(tower_id.empty()) << "the first four-body scene example is the tower";

  for (const auto& [type, body] : Examples(doc, "/v1/scenes/{id}/demonstrations", "post")) {
    HttpReply r =
        http.Post("/v1/scenes/" + tower_id + "/demonstrations", body, {"Content-Type: " + type});
    EXPECT_EQ(r.status, 201) << body << "\n" << r.body;
  }

  std::vector<std::string> jobs;
  const auto plans = Examples(doc, "/v1/scenes/{id}/plans", "post");
  ASSERT_FALSE(plans.empty());
  for (const auto& [type, body] : plans) {
    HttpReply r = http.Post("/v1/scenes/" + tower_id + "/plans", body, {"Content-Type: " + type});
    ASSERT_EQ(r.status, 202) << body << "\n" << r.body;
    jobs.push_back(json::parse(r.body)["id"]);
  }
  std::string graph_id;
  for (int i = 0; i < 3000 && graph_id.empty(); ++i) {
    const json job = json::parse(http.Get("/v1/jobs/" + jobs.front()).body);
    if (job["graph"].is_string()) graph_id = job["graph"];
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_FALSE(graph_id.empty());
  for (const auto& [type, body] : Examples(doc, "/v1/graphs/{id}/queries", "post")) {
    HttpReply r = http.Post("/v1/graphs/" + graph_id + "/queries", body, {"Content-Type: " + type});
    EXPECT_EQ(r.status, 200) << body << "\n" << r.body;
    EXPECT_TRUE(json::parse(r.body)["found"].get<bool>()) << body << "\n" << r.body;
  }
  for (const auto& [type, body] : Examples(doc, "/v1/graphs/{id}/motions", "post")) {
    HttpReply r = http.Post("/v1/graphs/" + graph_id + "/motions", body, {"Content-Type: " + type});
    EXPECT_EQ(r.status, 202) << body << "\n" << r.body;
  }
  // And the document itself is served.
  EXPECT_EQ(json::parse(http.Get("/openapi.json").body), doc);
}

}  // namespace
}  // namespace dismantle
