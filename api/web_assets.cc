#include "api/web_assets.h"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

#include "db/store.h"

namespace dismantle::api {
namespace {

namespace fs = std::filesystem;

// The library files the viewer imports, by URL name (/vendor/<name>) and path under
// node_modules. three.module.js imports ./three.core.js, so both sit under one URL folder; the
// addons import the bare name "three", which the page's import map points at three.module.js.
constexpr std::pair<const char*, const char*> kVendorFiles[] = {
    {"three.module.js", "three/build/three.module.js"},
    {"three.core.js", "three/build/three.core.js"},
    {"OrbitControls.js", "three/examples/jsm/controls/OrbitControls.js"},
    {"OBJLoader.js", "three/examples/jsm/loaders/OBJLoader.js"},
    {"STLLoader.js", "three/examples/jsm/loaders/STLLoader.js"},
    {"cytoscape.esm.min.mjs", "cytoscape/dist/cytoscape.esm.min.mjs"},
};

std::string ContentType(const fs::path& path) {
  const std::string ext = path.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".json") return "application/json";
  return "";
}

// Regular files only (following symlinks): a folder opens as a stream that reads as empty.
bool ReadWhole(const fs::path& path, std::string* out) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return false;
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream buffer;
  buffer << in.rdbuf();
  *out = buffer.str();
  return static_cast<bool>(in) || in.eof();
}

}  // namespace

WebAssets WebAssets::Load(const WebAssetsConfig& config) {
  WebAssets assets;
  std::string missing;
  std::error_code ec;
  const fs::path web_root(config.web_root);
  for (fs::directory_iterator it(web_root, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::path& path = it->path();
    const std::string name = path.filename().string();
    const std::string type = ContentType(path);
    if (name.empty() || name[0] == '.' || type.empty()) continue;
    File file{type, {}, {}};
    if (!ReadWhole(path, &file.body)) continue;
    file.etag = "\"" + db::Sha256Hex(file.body).substr(0, 32) + "\"";
    assets.files_.emplace(name, std::move(file));
  }
  if (assets.files_.count("index.html") == 0) {
    missing += " " + (web_root / "index.html").string();
  }
  const fs::path vendor_root(config.vendor_root);
  for (const auto& [url_name, relative] : kVendorFiles) {
    const fs::path path = vendor_root / relative;
    File file{ContentType(path), {}, {}};
    if (!ReadWhole(path, &file.body)) {
      missing += " " + path.string();
      continue;
    }
    file.etag = "\"" + db::Sha256Hex(file.body).substr(0, 32) + "\"";
    assets.vendor_.emplace(url_name, std::move(file));
  }
  if (!missing.empty()) {
    assets.problem_ = "the viewer's files are missing:" + missing +
                      " (run `npm ci` in the source tree, or pass --web-root and --vendor-root)";
  }
  return assets;
}

HttpResponse WebAssets::Serve(const std::map<std::string, File>& files, const std::string& name,
                              const HttpRequest& req, const char* cache_control) const {
  const auto it = files.find(name);
  if (it == files.end()) {
    return Problem(404, "not-found", "Not found", "no viewer file named '" + name + "'");
  }
  const File& file = it->second;
  HttpResponse r;
  if (IfNoneMatch(req, file.etag)) {
    r = NotModified(file.etag);
  } else {
    r.headers.emplace_back("ETag", file.etag);
    r.content_type = file.content_type;
    r.body = file.body;
  }
  r.headers.emplace_back("Cache-Control", cache_control);
  r.headers.emplace_back("X-Content-Type-Options", "nosniff");
  return r;
}

void WebAssets::Register(Router& router) const {
  // The handlers share this object's maps; it outlives the router (both live in RunServe).
  router.Add("GET", "/", [this](const HttpRequest& req) {
    if (!problem_.empty()) {
      return Problem(503, "viewer-unavailable", "Viewer unavailable", problem_);
    }
    // Revalidated on every load, so the files of a restarted server are picked up at once.
    return Serve(files_, "index.html", req, "no-cache");
  });
  router.Add("GET", "/assets/{name}", [this](const HttpRequest& req) {
    return Serve(files_, req.params[0], req, "no-cache");
  });
  router.Add("GET", "/vendor/{name}", [this](const HttpRequest& req) {
    return Serve(vendor_, req.params[0], req, "public, max-age=86400");
  });
}

}  // namespace dismantle::api
