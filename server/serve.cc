#include "server/serve.h"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "api/scene_json.h"
#include "db/store.h"
#include "server/job_runner.h"

namespace dismantle {

namespace {

// Stores the scene files not yet in the store (matched by name), through the API's own handler
// so that they are validated and normalised exactly as a client's upload.
void LoadScenes(const std::vector<std::string>& files, db::Store& store, const api::Router& router) {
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
    auto scene = ParseScene(text.str(), MeshResolver());
    if (scene && names.count(scene->name)) continue;  // loaded at an earlier start
    api::HttpRequest req;
    req.method = "POST";
    req.path = "/v1/scenes";
    req.body = text.str();
    std::vector<std::string> params;
    bool known = false;
    const api::Route* route = router.Match(req.method, req.path, &params, &known);
    if (route == nullptr) return;
    api::HttpResponse res = route->handler(req);
    if (res.status != 201) {
      spdlog::warn("scene {} not loaded: {}", file, res.body);
      continue;
    }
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
  JobRunner runner(**store, metrics, runner_options);
  api::Service service(**store, runner, config.limits, metrics);
  api::Router router;
  service.Register(router);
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

  std::thread stopper([&] {
    int sig = 0;
    sigwait(&signals, &sig);
    spdlog::info("signal {}: stopping", sig);
    service.set_ready(false);
    service.StopStreams();
    server.Stop();
  });
  runner.Start();
  service.set_ready(true);
  std::printf("dismantle serving on http://%s:%d/ (database %s)\n", config.http.host.c_str(),
              *port, std::filesystem::absolute(config.db_path).c_str());
  std::fflush(stdout);
  server.Run();
  // Running jobs are cancelled and put back in the queue; they run again at the next start.
  runner.Stop();
  if (stopper.joinable()) {
    // Run() can also end without a signal (listen failure): send one to release the stopper
    // (blocked everywhere, so it only wakes sigwait, or stays pending if that already ran).
    kill(getpid(), SIGTERM);
    stopper.join();
  }
  spdlog::info("stopped");
  return 0;
}

}  // namespace dismantle
