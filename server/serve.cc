#include "server/serve.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "db/store.h"
#include "server/job_runner.h"
#include "server/log_text.h"
#include "server/process_setup.h"
#include "server/task_worker.h"
#include "server/worker.h"

namespace dismantle {

namespace {

// Replaces every {"type": "mesh", "file": ...} of `shape` (or of a compound's parts) by the id
// of the uploaded file, posted through the API so that it is validated like a client's upload.
bool UploadMeshFiles(nlohmann::json& shape, const std::filesystem::path& base,
                     const std::vector<std::string>& roots, const api::Router& router,
                     const std::string& scene_file) {
  if (shape.is_object() && shape.value("type", "") == "compound" && shape.contains("parts")) {
    for (nlohmann::json& part : shape["parts"]) {
      if (part.contains("shape") &&
          !UploadMeshFiles(part["shape"], base, roots, router, scene_file)) {
        return false;
      }
    }
    return true;
  }
  if (!shape.is_object() || !shape.contains("file") || !shape["file"].is_string()) return true;
  // A scene file names meshes beside it or below, never elsewhere (an absolute path, "../",
  // or a symbolic link that leads out).
  const std::filesystem::path named = shape["file"].get<std::string>();
  std::error_code ec;
  const std::filesystem::path folder = std::filesystem::weakly_canonical(base, ec);
  const std::filesystem::path path = std::filesystem::weakly_canonical(base / named, ec);
  auto inside = [&](const std::filesystem::path& dir) {
    std::error_code dir_ec;
    const std::filesystem::path d = std::filesystem::weakly_canonical(dir, dir_ec);
    return !dir_ec && !d.empty() &&
           std::mismatch(d.begin(), d.end(), path.begin(), path.end()).first == d.end();
  };
  // Or in a folder the operator named with --load-mesh-root.
  const bool allowed = inside(folder) || std::any_of(roots.begin(), roots.end(), inside);
  if (named.is_absolute() || ec || !allowed) {
    spdlog::warn("scene {}: mesh file {} is outside the scene's folder {}", Printable(scene_file),
                 Printable(named.string()), Printable(folder.string()));
    return false;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    spdlog::warn("scene {}: cannot read mesh {}", Printable(scene_file), Printable(path.string()));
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
    spdlog::warn("scene {}: mesh {} refused: {}", Printable(scene_file), Printable(path.string()),
                 Printable(res.body));
    return false;
  }
  shape.erase("file");
  shape["mesh"] = nlohmann::json::parse(res.body)["id"];
  return true;
}

// Stores the scene files not yet in the store (matched by name), through the API's own handler
// so that they are validated and normalised exactly as a client's upload. Mesh files they name
// are uploaded first.
void LoadScenes(const std::vector<std::string>& files, const std::vector<std::string>& mesh_roots,
                db::Store& store, const api::Router& router) {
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
      spdlog::warn("cannot read scene {}", Printable(file));
      continue;
    }
    std::ostringstream text;
    text << in.rdbuf();
    nlohmann::json doc = nlohmann::json::parse(text.str(), nullptr, false);
    if (!doc.is_object()) {
      spdlog::warn("scene {} is not a JSON object", Printable(file));
      continue;
    }
    if (doc.contains("name") && !doc["name"].is_string()) {
      spdlog::warn("scene {} not loaded: /name must be a string", Printable(file));
      continue;
    }
    if (names.count(doc.value("name", ""))) continue;  // loaded at an earlier start
    bool meshes_ok = true;
    if (doc.contains("bodies") && doc["bodies"].is_array()) {
      // Absolute, so that a file named without a folder still has one to stay in.
      const std::filesystem::path base = std::filesystem::absolute(file).parent_path();
      for (nlohmann::json& body : doc["bodies"]) {
        if (body.is_object() && body.contains("shape")) {
          meshes_ok = meshes_ok && UploadMeshFiles(body["shape"], base, mesh_roots, router, file);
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
      spdlog::warn("scene {} not loaded: {}", Printable(file), Printable(res.body));
      continue;
    }
    names.insert(doc.value("name", ""));
    spdlog::info("loaded scene {}", Printable(file));
  }
}

// The admission of requests (api/admission.h): the served host names, and the tokens, which a
// server that binds anything but loopback must have.
Result<std::unique_ptr<api::Admission>> MakeAdmission(const ServeConfig& config) {
  api::AdmissionOptions options;
  options.allowed_hosts = api::ServedHosts(config.http.host, config.allowed_hosts);
  if (config.auth_token_file.empty()) {
    if (!api::IsLoopbackHost(config.http.host)) {
      return Fail(ErrorCode::kInvalidArgument,
                  "binding " + config.http.host +
                      " (not loopback) needs API tokens: --auth-token-file FILE (created with "
                      "a write token if missing; more with `dismantle token create`)");
    }
  } else {
    auto tokens = api::TokenSet::Load(config.auth_token_file);
    if (!tokens && tokens.error().code == ErrorCode::kNotFound) {
      auto token = api::AddToken(config.auth_token_file, api::TokenScope::kWrite, "admin");
      if (!token) return tl::unexpected(token.error());
      std::fprintf(stderr,
                   "dismantle serve: created %s with the write token \"admin\":\n  %s\n"
                   "Keep it: only its hash is stored. Send it as Authorization: Bearer <token>; "
                   "add tokens with `dismantle token create --file %s`.\n",
                   config.auth_token_file.c_str(), token->c_str(), config.auth_token_file.c_str());
      tokens = api::TokenSet::Load(config.auth_token_file);
    }
    if (!tokens) return tl::unexpected(tokens.error());
    if (tokens->empty()) {
      return Fail(ErrorCode::kInvalidArgument,
                  config.auth_token_file + " has no token; add one with `dismantle token create`");
    }
    options.tokens = std::move(*tokens);
  }
  if (options.allowed_hosts.empty()) {
    spdlog::warn("bound to {} without --allowed-host: any Host header is served", config.http.host);
  }
  return std::make_unique<api::Admission>(std::move(options));
}

}  // namespace

int RunServe(const ServeConfig& config) {
  // Signals are taken by one thread with sigwait; every other thread inherits the mask.
  sigset_t signals = StartProcess(config.log_level);

  db::StoreOptions store_options;
  store_options.max_bytes = config.max_db_bytes;
  store_options.lease_ms = static_cast<int64_t>(config.lease_s * 1000);
  store_options.worker_id = ProcessWorkerId();
  // Plans and checks listen on the store of their tasks (below); SQLite has no notifications.
  store_options.task_notifications = false;
  auto store = db::Store::Open(config.db_path, store_options);
  if (!store) {
    std::fprintf(stderr, "dismantle serve: %s\n", store.error().ToString().c_str());
    return 1;
  }
  JobRunnerOptions runner_options;
  runner_options.workers = std::max(0, config.workers);
  runner_options.SetLease(config.lease_s);
  // On SQLite every running job was this process's; on a shared store only the expired leases.
  auto recovered = (*store)->RecoverJobs(runner_options.lost_error_json);
  if (!recovered) {
    std::fprintf(stderr, "dismantle serve: recovery failed: %s\n",
                 recovered.error().ToString().c_str());
    return 1;
  }
  if (recovered->requeued + recovered->failed > 0) {
    spdlog::warn("recovered jobs: {} requeued, {} failed after too many attempts",
                 recovered->requeued, recovered->failed);
  }

  auto admission = MakeAdmission(config);
  if (!admission) {
    std::fprintf(stderr, "dismantle serve: %s\n", admission.error().message.c_str());
    return 2;
  }

  if (config.workers == 0 && !(*store)->shared()) {
    spdlog::warn("--workers 0 on a SQLite database: no process runs this server's jobs");
  }
  std::unique_ptr<db::Store> task_store;
  if ((*store)->shared() && runner_options.workers > 0) {
    db::StoreOptions task_store_options = store_options;
    task_store_options.generic_plans = true;
    task_store_options.task_notifications = true;
    auto opened = db::Store::Open(config.db_path, task_store_options);
    if (!opened) {
      std::fprintf(stderr, "dismantle serve: %s\n", opened.error().ToString().c_str());
      return 1;
    }
    task_store = std::move(*opened);
  }
  api::Metrics metrics;
  // Prepared scene geometry, shared by the plans of a scene and kept in the store across
  // restarts.
  api::GeometryCache geometry(config.geometry_cache, store->get());
  JobRunner runner(**store, metrics, runner_options, &geometry, task_store.get());
  // On a shared store a process that runs jobs also runs check tasks (server/task_worker.h).
  // The tasks of its plans and its check threads go through connections of their own, planned
  // as a worker's are (StoreOptions::generic_plans): the server's own plans, made for their
  // parameters until the planner settles on a generic one early in the process's life,
  // scanned the whole tasks table at claims and look-ups.
  std::unique_ptr<TaskWorker> checks;
  if (task_store) {
    TaskWorkerOptions task_options;
    task_options.threads =
        config.check_threads > 0
            ? config.check_threads
            : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    task_options.lease_renew_s = config.lease_s / 3.0;
    checks = std::make_unique<TaskWorker>(*task_store, geometry, metrics, task_options);
  }
  api::Service service(**store, runner, config.limits, metrics, &geometry);
  api::Router router;
  service.Register(router);
  const api::WebAssets web = api::WebAssets::Load({config.web_root, config.vendor_root});
  if (!web.problem().empty()) spdlog::warn("viewer unavailable at /: {}", web.problem());
  web.Register(router);
  HttpServerOptions http = config.http;
  http.max_body_bytes = config.limits.max_body_bytes;
  http.max_mesh_bytes = config.limits.max_mesh_bytes;
  HttpServer server(router, metrics, http, admission->get());
  auto port = server.Bind();
  if (!port) {
    std::fprintf(stderr, "dismantle serve: %s\n", port.error().ToString().c_str());
    return 1;
  }
  LoadScenes(config.load_scenes, config.load_mesh_roots, **store, router);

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
    if (checks) checks->Stop();
    server.Stop();
  });
  if (checks) checks->Start();
  runner.Start();
  service.set_ready(true);
  std::printf("dismantle serving on http://%s:%d/ (database %s)\n", config.http.host.c_str(), *port,
              db::DisplayLocation(config.db_path).c_str());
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
