// Fuzzes the HTTP request path of the real server: each input is the raw bytes a client sends
// on one connection (one request, several pipelined ones, or garbage). LLVMFuzzerInitialize
// builds the objects of RunServe (server/serve.cc) once, on a store in a temporary folder, and
// serves them on 127.0.0.1 at a port of the kernel's choosing; each input then goes over a new
// loopback connection, which is half-closed, and the answer is read until the server closes or
// 2 s pass. The server keeps its state between inputs (what one input stores, the next sees).
//
// So that requests can name something, the store is seeded with fixed ids (the seeds in
// corpus/http use them): scene kSceneId (examples/tower.json), a finished plan kJobId whose
// graph is kGraphId (computed once at start-up by the real job runner), a queued job
// kQueuedJobId, and the tetrahedron mesh of kTetObj (its id is its SHA-256). The job runner is
// then stopped: plans posted by inputs stay queued and never simulate.

#include <poll.h>
#include <signal.h>
#include <stdlib.h>
#include <unistd.h>

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include "api/geometry_cache.h"
#include "api/metrics.h"
#include "api/scene_json.h"
#include "api/service.h"
#include "api/web_assets.h"
#include "db/store.h"
#include "server/http_server.h"
#include "server/job_runner.h"

namespace dismantle {
namespace {

constexpr char kSceneId[] = "5ce0e000000000000000000000000001";
constexpr char kJobId[] = "10b00000000000000000000000000002";
constexpr char kGraphId[] = "96a00000000000000000000000000003";
constexpr char kQueuedJobId[] = "10b00000000000000000000000000004";
constexpr char kTetObj[] =
    "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
constexpr auto kReplyDeadline = std::chrono::seconds(2);

// The server and everything it uses, made once and never destroyed (the process ends with
// them running).
struct Harness {
  std::string dir;
  std::unique_ptr<db::Store> store;
  api::Metrics metrics;
  std::unique_ptr<api::GeometryCache> geometry;
  std::unique_ptr<JobRunner> runner;
  std::unique_ptr<api::Service> service;
  api::Router router;
  std::optional<api::WebAssets> web;  // its routes point into it
  std::unique_ptr<HttpServer> server;
  std::thread serving;
  int port = 0;
};
Harness* harness = nullptr;

[[noreturn]] void Die(const std::string& what) {
  std::fprintf(stderr, "fuzz_http: %s\n", what.c_str());
  std::exit(1);
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) Die("cannot read " + path);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

// Calls the router directly (no socket), as RunServe's LoadScenes does.
api::HttpResponse Call(const Harness& h, const std::string& method, const std::string& path,
                       const std::string& body) {
  api::HttpRequest req;
  req.method = method;
  req.path = path;
  req.body = body;
  bool known = false;
  const api::Route* route = h.router.Match(req.method, req.path, &req.params, &known);
  if (route == nullptr) Die("no route for " + method + " " + path);
  return route->handler(req);
}

// Stores the tower with kSceneId, runs one graph plan on it with the real job runner, and
// stores a copy of that job and graph under kJobId and kGraphId; then queues two jobs, which
// also keep the scene from being deleted (one has an id no input can know).
void Seed(Harness& h) {
  const api::HttpResponse mesh = Call(h, "POST", "/v1/meshes", kTetObj);
  if (mesh.status != 201) Die("seed mesh: " + mesh.body);

  Result<Scene> tower =
      ParseScene(ReadFile(DISMANTLE_SOURCE_DIR "/examples/tower.json"), MeshResolver());
  if (!tower) Die("seed scene: " + tower.error().ToString());
  db::SceneRecord scene;
  scene.id = kSceneId;
  scene.name = tower->name;
  scene.bodies = static_cast<int>(tower->bodies.size());
  scene.json = SceneToJson(*tower);
  if (auto put = h.store->PutScene(scene); !put) Die("seed scene: " + put.error().ToString());

  const api::HttpResponse plan =
      Call(h, "POST", std::string("/v1/scenes/") + kSceneId + "/plans", R"({"threads": 1})");
  if (plan.status != 202) Die("seed plan: " + plan.body);
  std::string first_job;
  for (const auto& [name, value] : plan.headers) {
    if (name == "Location") first_job = value.substr(value.rfind('/') + 1);
  }
  if (first_job.empty()) Die("seed plan: no Location in the answer");
  h.runner->Start();
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::minutes(5);
  Result<db::JobRecord> done = h.store->GetJob(first_job);
  while (done && !db::IsFinal(done->state) && std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    done = h.store->GetJob(first_job);
  }
  h.runner->Stop();
  if (!done || done->state != db::JobState::kSucceeded || done->graph_id.empty()) {
    Die("seed plan did not succeed: " + (done ? done->error_json : done.error().ToString()));
  }
  Result<db::GraphRecord> graph = h.store->GetGraph(done->graph_id);
  if (!graph) Die("seed graph: " + graph.error().ToString());

  db::JobRecord copy = *done;
  copy.id = kJobId;
  copy.idempotency_key.clear();
  if (auto q = h.store->EnqueueJob(copy); !q) Die("seed job: " + q.error().ToString());
  Result<std::optional<db::JobRecord>> claimed = h.store->ClaimNextJob();
  if (!claimed || !*claimed || (*claimed)->id != kJobId) Die("seed job: not claimed");
  graph->id = kGraphId;
  graph->job_id = kJobId;
  graph->created_at_ms = 0;
  if (auto f = h.store->FinishJob(kJobId, db::JobState::kSucceeded, done->summary_json,
                                  done->result_json, "", *graph);
      !f) {
    Die("seed graph: " + f.error().ToString());
  }
  copy.id = kQueuedJobId;
  if (auto q = h.store->EnqueueJob(copy); !q) Die("seed queued job: " + q.error().ToString());
  copy.id.clear();
  if (auto q = h.store->EnqueueJob(copy); !q) Die("seed queued job: " + q.error().ToString());
}

void RemoveDir() {
  if (harness == nullptr) return;
  std::error_code ec;
  std::filesystem::remove_all(harness->dir, ec);
}

void Start() {
  // A peer that closes early must not kill the process (RunServe ignores SIGPIPE too).
  signal(SIGPIPE, SIG_IGN);
  harness = new Harness();
  Harness& h = *harness;
  const char* base = std::getenv("TMPDIR");
  std::string pattern =
      std::string(base != nullptr && *base != '\0' ? base : "/tmp") + "/dismantle-fuzz-XXXXXX";
  if (::mkdtemp(pattern.data()) == nullptr) Die("mkdtemp failed for " + pattern);
  h.dir = pattern;
  std::atexit(RemoveDir);

  auto store = db::Store::Open(h.dir + "/dismantle.db");
  if (!store) Die(store.error().ToString());
  h.store = std::move(*store);
  h.geometry = std::make_unique<api::GeometryCache>(api::GeometryCacheLimits{}, h.store.get());
  JobRunnerOptions runner_options;
  runner_options.workers = 1;
  h.runner = std::make_unique<JobRunner>(*h.store, h.metrics, runner_options, h.geometry.get());
  api::ServiceLimits limits;
  limits.max_live_jobs = 0;  // no limit: posted plans queue up and never run
  limits.max_event_streams = 2;
  limits.event_poll_interval_s = 0.05;
  limits.event_keepalive_s = 0.5;  // a stream whose client left notices within half a second
  h.service =
      std::make_unique<api::Service>(*h.store, *h.runner, limits, h.metrics, h.geometry.get());
  h.service->Register(h.router);
  h.web = api::WebAssets::Load({DISMANTLE_SOURCE_DIR "/web", DISMANTLE_SOURCE_DIR "/node_modules"});
  h.web->Register(h.router);
  Seed(h);

  HttpServerOptions http;
  http.host = "127.0.0.1";
  http.port = 0;
  http.threads = 8;
  http.max_body_bytes = limits.max_body_bytes;
  http.max_mesh_bytes = limits.max_mesh_bytes;
  http.read_timeout_s = 1;
  http.write_timeout_s = 1;
  http.keep_alive_timeout_s = 1;
  http.access_log = false;
  h.server = std::make_unique<HttpServer>(h.router, h.metrics, http);
  Result<int> port = h.server->Bind();
  if (!port) Die(port.error().ToString());
  h.port = *port;
  h.service->set_ready(true);
  h.serving = std::thread([&h] {
    h.server->Run();
  });
}

// Sends `bytes` on a new connection, half-closes it and reads until the server closes or the
// deadline passes.
void Exchange(int port, const uint8_t* bytes, size_t size) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) Die("socket failed");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    Die("connect to the server failed");
  }
  const auto deadline = std::chrono::steady_clock::now() + kReplyDeadline;
  auto ms_left = [&] {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    return static_cast<int>(std::max<int64_t>(0, left.count()));
  };
  // The server may answer and close before it has read everything: stop sending then.
  size_t sent = 0;
  while (sent < size && ms_left() > 0) {
    pollfd p{fd, POLLOUT, 0};
    if (::poll(&p, 1, ms_left()) <= 0) break;
    const ssize_t n = ::send(fd, bytes + sent, size - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n <= 0) break;
    sent += static_cast<size_t>(n);
  }
  ::shutdown(fd, SHUT_WR);
  char buffer[16384];
  while (ms_left() > 0) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, ms_left()) <= 0) break;
    const ssize_t n = ::recv(fd, buffer, sizeof buffer, 0);
    if (n <= 0) break;
  }
  ::close(fd);
}

}  // namespace
}  // namespace dismantle

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  dismantle::Start();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  dismantle::Exchange(dismantle::harness->port, data, size);
  return 0;
}
