#include "server/serve.h"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "db/store.h"
#include "server/job_runner.h"

namespace dismantle {

namespace {

// Replaces every {"type": "mesh", "file": ...} of `shape` (or of a compound's parts) by the id
// of the uploaded file, posted through the API so that it is validated like a client's upload.
bool UploadMeshFiles(nlohmann::json& shape, const std::filesystem::path& base,
                     const api::Router& router, const std::string& scene_file) {
  if (shape.is_object() && shape.value("type", "") == "compound" && shape.contains("parts")) {
    for (nlohmann::json& part : shape["parts"]) {
      if (part.contains("shape") && !UploadMeshFiles(part["shape"], base, router, scene_file)) {
        return false;
      }
    }
    return true;
  }
  if (!shape.is_object() || !shape.contains("file") || !shape["file"].is_string()) return true;
  std::filesystem::path path = shape["file"].get<std::string>();
  if (path.is_relative()) path = base / path;
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    spdlog::warn("scene {}: cannot read mesh {}", scene_file, path.string());
    return false;
  }
  std::ostringstream bytes;
  bytes << in.rdbuf();
  api::HttpRequest req;
  req.method = "POST";
  req.path = "/v1/meshes";
  req.body = bytes.str();
  std::string ext = path.extension().string();
  if (ext == ".obj" || ext == ".OBJ") req.query.emplace("format", "obj");
  if (ext == ".stl" || ext == ".STL") req.query.emplace("format", "stl");
  std::vector<std::string> params;
  bool known = false;
  const api::Route* route = router.Match(req.method, req.path, &params, &known);
  const api::HttpResponse res = route->handler(req);
  if (res.status != 201 && res.status != 200) {
    spdlog::warn("scene {}: mesh {} refused: {}", scene_file, path.string(), res.body);
    return false;
  }
  shape.erase("file");
  shape["mesh"] = nlohmann::json::parse(res.body)["id"];
  return true;
}

// Stores the scene files not yet in the store (matched by name), through the API's own handler
// so that they are validated and normalised exactly as a client's upload. Mesh files they name
// are uploaded first.
void LoadScenes(const std::vector<std::string>& files, db::Store& store,
                const api::Router& router) {
  std::set<std::string> names;
  std::string token;
  do {
    auto page = store.ListScenes(1000, token);
    if (!page) break;
    for (const db::SceneRecord& s : page->items)
      names.insert(s.name);
    token = page->next_page_token;
  } while (!token.empty());
  for (const std::string& file : files) {
    std::ifstream in(file, std::ios::binary);
    if (!in) {
      spdlog::warn("cannot read scene {}", file);
      continue;
    }
    std::ostringstream text;
    text << in.rdbuf();
    nlohmann::json doc = nlohmann::json::parse(text.str(), nullptr, false);
    if (!doc.is_object()) {
      spdlog::warn("scene {} is not a JSON object", file);
      continue;
    }
    if (names.count(doc.value("name", ""))) continue;  // loaded at an earlier start
    bool meshes_ok = true;
    if (doc.contains("bodies") && doc["bodies"].is_array()) {
      const std::filesystem::path base = std::filesystem::path(file).parent_path();
      for (nlohmann::json& body : doc["bodies"]) {
        if (body.is_object() && body.contains("shape")) {
          meshes_ok = meshes_ok && UploadMeshFiles(body["shape"], base, router, file);
        }
      }
    }
    if (!meshes_ok) continue;
    api::HttpRequest req;
    req.method = "POST";
    req.path = "/v1/scenes";
    req.body = doc.dump();
    std::vector<std::string> params;
    bool known = false;
    const api::Route* route = router.Match(req.method, req.path, &params, &known);
    if (route == nullptr) return;
    api::HttpResponse res = route->handler(req);
    if (res.status != 201) {
      spdlog::warn("scene {} not loaded: {}", file, res.body);
      continue;
    }
    names.insert(doc.value("name", ""));
    spdlog::info("loaded scene {}", file);
  }
}

}  // namespace

int RunServe(const ServeConfig& config) {
  auto logger = spdlog::stderr_color_mt("dismantle");
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(config.log_level));

  // Signals are taken by one thread with sigwait; every other thread inherits the mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  auto store = db::Store::Open(config.db_path);
  if (!store) {
    std::fprintf(stderr, "dismantle serve: %s\n", store.error().ToString().c_str());
    return 1;
  }
  auto recovered = (*store)->RecoverJobs(
      R"({"type":"urn:dismantle:problem:worker-lost","title":"Worker lost","status":500,)"
      R"("detail":"the server stopped while this job ran, on every attempt"})");
  if (!recovered) {
    std::fprintf(stderr, "dismantle serve: recovery failed: %s\n",
                 recovered.error().ToString().c_str());
    return 1;
  }
  if (recovered->requeued + recovered->failed > 0) {
    spdlog::warn("recovered jobs: {} requeued, {} failed after too many attempts",
                 recovered->requeued, recovered->failed);
  }

  api::Metrics metrics;
  JobRunnerOptions runner_options;
  runner_options.workers = std::max(1, config.workers);
  // Prepared scene geometry, shared by the plans of a scene and kept in the store across
  // restarts.
  api::GeometryCache geometry(config.geometry_cache, store->get());
  JobRunner runner(**store, metrics, runner_options, &geometry);
  api::Service service(**store, runner, config.limits, metrics, &geometry);
  api::Router router;
  service.Register(router);
  const api::WebAssets web = api::WebAssets::Load({config.web_root, config.vendor_root});
  if (!web.problem().empty()) spdlog::warn("viewer unavailable at /: {}", web.problem());
  web.Register(router);
  HttpServerOptions http = config.http;
  http.max_body_bytes = config.limits.max_body_bytes;
  http.max_mesh_bytes = config.limits.max_mesh_bytes;
  HttpServer server(router, metrics, http);
  auto port = server.Bind();
  if (!port) {
    std::fprintf(stderr, "dismantle serve: %s\n", port.error().ToString().c_str());
    return 1;
  }
  LoadScenes(config.load_scenes, **store, router);

  std::atomic<bool> signalled{false};
  std::thread stopper([&] {
    int sig = 0;
    sigwait(&signals, &sig);
    signalled = true;
    spdlog::info("signal {}: stopping", sig);
    service.set_ready(false);
    service.StopStreams();
    // Workers first: running plans are cancelled and put back in the queue at once, instead of
    // running on while httplib waits out idle keep-alive connections.
    runner.Stop();
    server.Stop();
  });
  runner.Start();
  service.set_ready(true);
  std::printf("dismantle serving on http://%s:%d/ (database %s)\n", config.http.host.c_str(), *port,
              std::filesystem::absolute(config.db_path).c_str());
  std::fflush(stdout);
  server.Run();
  // Run() can also end without a signal (listen failure): send one to release the stopper
  // (blocked everywhere, so it only wakes sigwait).
  if (!signalled) kill(getpid(), SIGTERM);
  stopper.join();
  runner.Stop();  // a no-op after the stopper's
  spdlog::info("stopped");
  return 0;
}

}  // namespace dismantle
