// The OpenAPI document and the server agree: every route the service and the viewer's files
// register is documented with its method, every documented operation is registered, and the
// embedded document is the checked-in file.

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "api/openapi.h"
#include "api/service.h"
#include "api/web_assets.h"
#include "db/store.h"

namespace dismantle::api {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

class NoJobs final : public JobControl {
 public:
  void Wake() override {}
  void Cancel(const std::string&) override {}
  std::optional<std::string> LiveProgress(const std::string&) override { return std::nullopt; }
};

std::set<std::string> RegisteredRoutes() {
  std::string dir = (fs::temp_directory_path() / "dismantle_openapi_XXXXXX").string();
  EXPECT_NE(::mkdtemp(dir.data()), nullptr);
  std::set<std::string> out;
  {
    auto store = db::Store::Open(dir + "/test.db");
    EXPECT_TRUE(store) << store.error().ToString();
    if (!store) return out;
    NoJobs jobs;
    Metrics metrics;
    Service dut(**store, jobs, ServiceLimits{}, metrics);
    Router router;
    dut.Register(router);
    // The routes do not depend on which files are found.
    const WebAssets web = WebAssets::Load({dir + "/web", dir + "/node_modules"});
    web.Register(router);
    for (const Route& r : router.routes())
      out.insert(r.method + " " + r.path_template);
  }
  fs::remove_all(dir);
  return out;
}

std::set<std::string> DocumentedRoutes(const json& doc) {
  std::set<std::string> out;
  for (const auto& [path, item] : doc["paths"].items()) {
    for (const auto& [method, op] : item.items()) {
      if (method == "parameters" || method == "summary" || method == "description") continue;
      std::string upper = method;
      for (char& c : upper)
        c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
      out.insert(upper + " " + path);
    }
  }
  return out;
}

TEST(OpenApiRoutesTest, EveryRegisteredRouteIsDocumentedAndBack) {
  const json doc = json::parse(OpenApiDocument());
  const std::set<std::string> registered = RegisteredRoutes();
  const std::set<std::string> documented = DocumentedRoutes(doc);
  ASSERT_GT(registered.size(), 20u);
  for (const char* viewer : {"GET /", "GET /assets/{name}", "GET /vendor/{name}"})
    EXPECT_TRUE(registered.count(viewer)) << viewer;
  for (const std::string& r : registered)
    EXPECT_TRUE(documented.count(r)) << r << " is served but not in api/openapi.json";
  for (const std::string& d : documented)
    EXPECT_TRUE(registered.count(d)) << d << " is documented but not served";
}

TEST(OpenApiRoutesTest, EmbeddedDocumentIsTheCheckedInFile) {
  std::ifstream in(std::string(DISMANTLE_SOURCE_DIR) + "/api/openapi.json");
  std::ostringstream text;
  text << in.rdbuf();
  EXPECT_EQ(json::parse(OpenApiDocument()), json::parse(text.str()));
  const json doc = json::parse(text.str());
  EXPECT_EQ(doc["openapi"].get<std::string>().substr(0, 3), "3.1");
}

}  // namespace
}  // namespace dismantle::api
