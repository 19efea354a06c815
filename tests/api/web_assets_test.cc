// The viewer's files: served by name from what was read at start-up, with content types, ETags
// and 304s; nothing else on disk is reachable; missing files make `/` a 503 and nothing else.

#include "api/web_assets.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace dismantle::api {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The vendor files WebAssets looks for, by path under node_modules.
constexpr const char* kVendorPaths[] = {
    "three/build/three.module.js",
    "three/build/three.core.js",
    "three/examples/jsm/controls/OrbitControls.js",
    "three/examples/jsm/loaders/OBJLoader.js",
    "three/examples/jsm/loaders/STLLoader.js",
    "cytoscape/dist/cytoscape.esm.min.mjs",
};

// Paths (as routed, i.e. URL-decoded, except the %-forms that test a literal name) that must
// reach no file: path tricks, hidden files, unknown extensions, subfolders, files outside the
// roots, and names of one map asked of the other.
constexpr const char* kNotServed[] = {
    "/assets/..",
    "/assets/.",
    "/assets/%2e%2e",
    "/assets/..%2fsecret.txt",
    "/assets/.hidden",
    "/assets/.env.js",
    "/assets/README.md",
    "/assets/notes",
    "/assets/index.html/",
    "/assets/sub",
    "/assets/sub/nested.js",
    "/assets/nested.js",
    "/assets/secret.txt",
    "/assets/secret.js",
    "/assets/../secret.txt",
    "/assets/",
    "/assets/three.module.js",
    "/vendor/app.js",
    "/vendor/..",
    "/vendor/three",
    "/vendor/build/three.module.js",
    "/vendor/three%2fbuild%2fthree.module.js",
    "/vendor/secret.js",
    "/index.html",
    "/secret.txt",
};

void WriteFile(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

// A temporary tree: <dir>/secret.txt (outside both roots), <dir>/web (the web root) and
// <dir>/node_modules (the vendor root), with small fake files.
class WebAssetsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = (fs::temp_directory_path() / "dismantle_web_XXXXXX").string();
    ASSERT_NE(::mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
    WriteFile(dir_ / "secret.txt", "outside the root");
    WriteFile(dir_ / "secret.js", "outside the root");
    WriteFile(web() / "index.html", "<!doctype html><title>Dismantle</title>");
    WriteFile(web() / "app.js", "console.log('app');");
    WriteFile(web() / "viewer.css", "body { margin: 0; }");
    WriteFile(web() / "favicon.svg", "<svg xmlns=\"http://www.w3.org/2000/svg\"/>");
    WriteFile(web() / ".hidden", "hidden");
    WriteFile(web() / ".env.js", "hidden");
    WriteFile(web() / "README.md", "not served");
    WriteFile(web() / "notes", "no extension");
    WriteFile(web() / "sub" / "nested.js", "nested");
    for (const char* path : kVendorPaths)
      WriteFile(vendor() / path, std::string("// ") + path);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  fs::path web() const { return dir_ / "web"; }
  fs::path vendor() const { return dir_ / "node_modules"; }
  WebAssets Load() const { return WebAssets::Load({web().string(), vendor().string()}); }

  // Routes `GET path` through `router` as the server would (path already URL-decoded).
  static HttpResponse Get(const Router& router, const std::string& path,
                          const std::string& if_none_match = "") {
    HttpRequest req;
    req.method = "GET";
    req.path = path;
    if (!if_none_match.empty()) req.headers.emplace("if-none-match", if_none_match);
    bool path_known = false;
    const Route* route = router.Match("GET", path, &req.params, &path_known);
    if (route == nullptr) return Problem(404, "not-found", "Not found", "no route for " + path);
    return route->handler(req);
  }

  static std::string Header(const HttpResponse& r, const std::string& name) {
    for (const auto& [key, value] : r.headers)
      if (key == name) return value;
    return "";
  }

  fs::path dir_;
};

// `/` is index.html as text/html, with a strong ETag, no-cache and nosniff.
TEST_F(WebAssetsTest, RootServesIndexHtml) {
  const WebAssets dut = Load();
  EXPECT_EQ(dut.problem(), "");
  Router router;
  dut.Register(router);
  const HttpResponse r = Get(router, "/");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.content_type, "text/html; charset=utf-8");
  EXPECT_EQ(r.body, "<!doctype html><title>Dismantle</title>");
  EXPECT_EQ(Header(r, "Cache-Control"), "no-cache");
  EXPECT_EQ(Header(r, "X-Content-Type-Options"), "nosniff");
  const std::string etag = Header(r, "ETag");
  ASSERT_GE(etag.size(), 3u);
  EXPECT_EQ(etag.front(), '"');
  EXPECT_EQ(etag.back(), '"');
}

// Each file under /assets has the content type of its extension.
TEST_F(WebAssetsTest, AssetsHaveTheirContentTypes) {
  const WebAssets dut = Load();
  Router router;
  dut.Register(router);
  HttpResponse r = Get(router, "/assets/app.js");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.content_type, "text/javascript; charset=utf-8");
  EXPECT_EQ(r.body, "console.log('app');");
  EXPECT_EQ(Get(router, "/assets/viewer.css").content_type, "text/css; charset=utf-8");
  EXPECT_EQ(Get(router, "/assets/favicon.svg").content_type, "image/svg+xml");
  EXPECT_EQ(Get(router, "/assets/index.html").content_type, "text/html; charset=utf-8");
  r = Get(router, "/vendor/three.module.js");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.content_type, "text/javascript; charset=utf-8");
  EXPECT_EQ(r.body, "// three/build/three.module.js");
  EXPECT_EQ(Header(r, "Cache-Control"), "public, max-age=86400");
  EXPECT_EQ(Header(r, "X-Content-Type-Options"), "nosniff");
  EXPECT_EQ(Get(router, "/vendor/cytoscape.esm.min.mjs").content_type,
            "text/javascript; charset=utf-8");
  // index.html, app.js, viewer.css and favicon.svg; nothing else of the folder.
  EXPECT_EQ(dut.size(), 4u);
}

// A problem+json answer with this status, urn:dismantle:problem:<type>, and `detail_part` in
// its detail.
void ExpectProblem(const HttpResponse& r, int status, const std::string& type,
                   const std::string& detail_part) {
  EXPECT_EQ(r.status, status) << r.body;
  EXPECT_EQ(r.content_type, "application/problem+json");
  const json problem = json::parse(r.body);
  EXPECT_EQ(problem["type"], "urn:dismantle:problem:" + type);
  EXPECT_EQ(problem["status"], status);
  EXPECT_NE(problem["detail"].get<std::string>().find(detail_part), std::string::npos) << r.body;
}

// An unknown name is a 404 problem; names that look like paths, hidden files, files without a
// known extension, files in subfolders and files outside the roots are all unknown names.
TEST_F(WebAssetsTest, OnlyKnownNamesAreServed) {
  const WebAssets dut = Load();
  Router router;
  dut.Register(router);
  ExpectProblem(Get(router, "/assets/missing.js"), 404, "not-found", "missing.js");

  for (const char* path : kNotServed) {
    const HttpResponse reply = Get(router, path);
    EXPECT_EQ(reply.status, 404) << path;
    EXPECT_EQ(reply.content_type, "application/problem+json") << path;
    EXPECT_EQ(reply.body.find("outside the root"), std::string::npos) << path;
  }
}

// A request with the current ETag in If-None-Match is 304 without a body; a stale one is 200.
TEST_F(WebAssetsTest, IfNoneMatchGivesNotModified) {
  const WebAssets dut = Load();
  Router router;
  dut.Register(router);
  for (const std::string path : {"/", "/assets/app.js", "/vendor/OrbitControls.js"}) {
    const HttpResponse first = Get(router, path);
    ASSERT_EQ(first.status, 200) << path;
    const std::string etag = Header(first, "ETag");
    for (const std::string& header : {etag, "W/" + etag, "\"stale\", " + etag, std::string("*")}) {
      const HttpResponse again = Get(router, path, header);
      EXPECT_EQ(again.status, 304) << path << " " << header;
      EXPECT_EQ(again.body, "") << path;
      EXPECT_EQ(again.content_type, "") << path;
      EXPECT_EQ(Header(again, "ETag"), etag) << path;
    }
    EXPECT_EQ(Get(router, path, "\"stale\"").status, 200) << path;
  }
  // Different content, different tag.
  EXPECT_NE(Header(Get(router, "/assets/app.js"), "ETag"),
            Header(Get(router, "/assets/viewer.css"), "ETag"));
}

// Without index.html `/` is 503 viewer-unavailable naming it; the other files still serve.
TEST_F(WebAssetsTest, MissingIndexMakesRootUnavailable) {
  fs::remove(web() / "index.html");
  const WebAssets dut = Load();
  const std::string missing = (web() / "index.html").string();
  EXPECT_NE(dut.problem().find(missing), std::string::npos) << dut.problem();
  Router router;
  dut.Register(router);
  ExpectProblem(Get(router, "/"), 503, "viewer-unavailable", missing);
  EXPECT_EQ(Get(router, "/assets/app.js").status, 200);
  EXPECT_EQ(Get(router, "/vendor/three.module.js").status, 200);
}

// Without a vendor file (or with a folder in its place) `/` is 503 naming it; /assets serves.
TEST_F(WebAssetsTest, MissingVendorFileMakesRootUnavailable) {
  const fs::path stl = vendor() / "three/examples/jsm/loaders/STLLoader.js";
  const fs::path core = vendor() / "three/build/three.core.js";
  fs::remove(stl);
  fs::remove(core);
  fs::create_directory(core);
  const WebAssets dut = Load();
  Router router;
  dut.Register(router);
  const HttpResponse r = Get(router, "/");
  EXPECT_EQ(r.status, 503);
  const std::string detail = json::parse(r.body)["detail"];
  EXPECT_NE(detail.find(stl.string()), std::string::npos) << detail;
  EXPECT_NE(detail.find(core.string()), std::string::npos) << detail;
  EXPECT_NE(detail.find("npm ci"), std::string::npos) << detail;
  EXPECT_EQ(Get(router, "/assets/app.js").status, 200);
  EXPECT_EQ(Get(router, "/assets/index.html").status, 200);
  EXPECT_EQ(Get(router, "/vendor/STLLoader.js").status, 404);
  EXPECT_EQ(Get(router, "/vendor/three.core.js").status, 404);
  EXPECT_EQ(Get(router, "/vendor/three.module.js").status, 200);
}

// Folders that do not exist: nothing is served, `/` names what is missing, nothing throws.
TEST_F(WebAssetsTest, NonexistentRootsServeNothing) {
  const WebAssets dut =
      WebAssets::Load({(dir_ / "nowhere").string(), (dir_ / "nowhere/node_modules").string()});
  EXPECT_EQ(dut.size(), 0u);
  Router router;
  dut.Register(router);
  const HttpResponse r = Get(router, "/");
  EXPECT_EQ(r.status, 503);
  EXPECT_NE(r.body.find("nowhere"), std::string::npos);
  EXPECT_EQ(Get(router, "/assets/app.js").status, 404);
  EXPECT_EQ(Get(router, "/vendor/three.module.js").status, 404);
}

// A symlink loop in the web root is skipped, not fatal (start-up never fails on the viewer).
TEST_F(WebAssetsTest, SymlinkLoopIsSkipped) {
  fs::create_symlink(web() / "loop.js", web() / "loop.js");
  const WebAssets dut = Load();
  EXPECT_EQ(dut.problem(), "");
  EXPECT_EQ(dut.size(), 4u);
}

}  // namespace
}  // namespace dismantle::api
