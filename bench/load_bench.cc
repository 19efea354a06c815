// T1 load (docs/http-api.md, research/reliability.md section 4 T1): read latency of the real
// `dismantle serve` while every plan worker simulates. Starts the server on port 0 with a temp
// database, uploads examples/six_stacks.json and examples/experiment3.json, plans six_stacks
// with optimization C (a 46,655-node graph), then keeps every worker busy with
// experiment3 plans ({"optimizations":"none","threads":1}, ~10 s of simulation each) and runs N
// closed-loop clients, each on its own keep-alive connection, cycling over the read endpoints.
// Prints a markdown table: requests, req/s, p50/p90/p99/max latency, errors, busy workers, CPU
// shares; then p50/p99 per endpoint and the server's own handler time (GET /metrics), a burst of
// new connections (one GET /healthz each) and 32 clients reading a graph not yet cached.
//   load_bench [--seconds D] [--clients 1,8,32,64] [--workers W] [--http-threads T]
//              [--burst N]
// Exit code 0 unless the setup failed; the goal (p99 <= 50 ms, 0 errors at 32 clients while
// every worker simulates) is printed as MET or MISSED.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>
#include <sys/resource.h>

#include "tests/support/http_client.h"
#include "tests/support/server_process.h"

namespace {

using dismantle::testing::HttpClient;
using dismantle::testing::HttpReply;
using dismantle::testing::ServerProcess;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr int kGoalClients = 32;
constexpr double kGoalP99Ms = 50.0;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

bool Ok(int status) {
  return status >= 200 && status < 300;
}

json Parse(const HttpReply& r) {
  return json::parse(r.body, nullptr, false);
}

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// Percentile of sorted values (nearest rank).
double Percentile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return 0.0;
  size_t rank = static_cast<size_t>(p / 100.0 * static_cast<double>(sorted.size()) + 0.999999);
  rank = std::clamp<size_t>(rank, 1, sorted.size());
  return sorted[rank - 1];
}

// utime + stime of a process in seconds (from /proc/<pid>/stat).
double ProcessCpuSeconds(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t close = text.rfind(')');
  if (close == std::string::npos) return 0.0;
  std::istringstream fields(text.substr(close + 2));
  std::string f;
  double utime = 0, stime = 0;
  for (int i = 3; fields >> f; ++i) {
    if (i == 14) utime = std::atof(f.c_str());
    if (i == 15) {
      stime = std::atof(f.c_str());
      break;
    }
  }
  return (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string a;
  in >> a;
  return a;
}

struct JobCounts {
  int running = 0;
  int queued = 0;
  std::vector<std::string> live;  // queued or running job ids
};

// Counts the jobs by state with GET /v1/jobs (every page).
JobCounts CountJobs(HttpClient& client) {
  JobCounts counts;
  std::string token;
  for (int guard = 0; guard < 100; ++guard) {
    std::string target = "/v1/jobs?page_size=1000";
    if (!token.empty()) target += "&page_token=" + token;
    const HttpReply r = client.Get(target);
    if (!Ok(r.status)) break;
    const json page = Parse(r);
    if (page.is_discarded()) break;
    for (const json& job : page.value("items", json::array())) {
      const std::string state = job.value("state", "");
      if (state == "running") ++counts.running;
      if (state == "queued") ++counts.queued;
      if (state == "running" || state == "queued") counts.live.push_back(job.value("id", ""));
    }
    token = page.value("next_page_token", "");
    if (token.empty()) break;
  }
  return counts;
}

struct Targets {
  std::string graph_job;  // the finished six_stacks job
  std::string busy_job;   // a running experiment3 job
  std::string scene;      // six_stacks
  std::string graph;      // its graph
  std::string root_mask;
};

constexpr int kEndpoints = 6;
const char* const kEndpointNames[kEndpoints] = {"GET /v1/jobs/{id}",
                                                "GET /v1/scenes/{id}",
                                                "GET /v1/graphs/{id}",
                                                "GET /v1/graphs/{id}/nodes?page_size=50",
                                                "GET /v1/graphs/{id}/nodes/{mask}",
                                                "GET /healthz"};

// CPU seconds of every thread of a process, from /proc/<pid>/task/<tid>/stat.
std::map<int, double> ThreadCpuSeconds(pid_t pid) {
  std::map<int, double> out;
  std::error_code ec;
  for (const auto& entry :
       std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
    const int tid = std::atoi(entry.path().filename().c_str());
    std::ifstream in(entry.path() / "stat");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t close = text.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream fields(text.substr(close + 2));
    std::string f;
    double utime = 0, stime = 0;
    for (int i = 3; fields >> f; ++i) {
      if (i == 14) utime = std::atof(f.c_str());
      if (i == 15) {
        stime = std::atof(f.c_str());
        break;
      }
    }
    out[tid] = (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
  }
  return out;
}

double SelfCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

// The server's own request-duration histogram (handler time inside Dispatch, without the
// queueing, parsing and writing around it), from GET /metrics.
struct HandlerHistogram {
  std::vector<std::pair<double, double>> buckets;  // (le, cumulative count)
  double sum = 0, count = 0;
};

HandlerHistogram ReadHandlerHistogram(HttpClient& client) {
  HandlerHistogram h;
  const HttpReply r = client.Get("/metrics");
  std::istringstream lines(r.body);
  std::string line;
  const std::string bucket = "dismantle_http_request_duration_seconds_bucket{le=\"";
  while (std::getline(lines, line)) {
    if (line.rfind(bucket, 0) == 0) {
      const size_t q = line.find('"', bucket.size());
      const std::string le = line.substr(bucket.size(), q - bucket.size());
      h.buckets.emplace_back(le == "+Inf" ? 1e300 : std::atof(le.c_str()),
                             std::atof(line.c_str() + line.rfind(' ') + 1));
    } else if (line.rfind("dismantle_http_request_duration_seconds_sum ", 0) == 0) {
      h.sum = std::atof(line.c_str() + line.rfind(' ') + 1);
    } else if (line.rfind("dismantle_http_request_duration_seconds_count ", 0) == 0) {
      h.count = std::atof(line.c_str() + line.rfind(' ') + 1);
    }
  }
  return h;
}

// Mean and the bucket bound under which 99% of the requests between two snapshots fell.
void HandlerStats(const HandlerHistogram& a, const HandlerHistogram& b, double* mean_ms,
                  double* p99_bound_ms) {
  const double n = b.count - a.count;
  *mean_ms = n > 0 ? (b.sum - a.sum) / n * 1e3 : 0.0;
  *p99_bound_ms = 0;
  for (size_t i = 0; i < b.buckets.size() && i < a.buckets.size(); ++i) {
    if (b.buckets[i].second - a.buckets[i].second >= 0.99 * n) {
      *p99_bound_ms = b.buckets[i].first * 1e3;
      return;
    }
  }
}

struct LevelResult {
  int clients = 0;
  double seconds = 0;
  size_t requests = 0;
  size_t errors = 0;
  size_t conn_errors = 0;
  std::vector<double> latencies_ms;                // sorted
  std::vector<double> by_endpoint_ms[kEndpoints];  // sorted
  int busy_before = 0, busy_after = 0, workers = 0;
  double server_cpu = 0;  // server CPU seconds per wall second during the level
  double sim_cpu = 0;     // of those, the `workers` busiest threads (the simulating workers)
  double client_cpu = 0;  // this process (the clients) per wall second
  double handler_mean_ms = 0, handler_p99_bound_ms = 0;  // server-side, from /metrics
  std::string load;
};

struct ClientRecord {
  std::vector<double> latencies_ms[kEndpoints];
  size_t errors = 0;
  size_t conn_errors = 0;
};

// One closed-loop client: its own keep-alive connection, the endpoints in turn.
void ClientLoop(int port, int index, const Targets& t, Clock::time_point until, ClientRecord* rec) {
  HttpClient client(port, 10.0);
  std::string page_token;
  std::string mask = t.root_mask;
  int step = index;  // clients start at different endpoints
  std::vector<std::string> masks;
  while (Clock::now() < until) {
    std::string target;
    const int which = step % kEndpoints;
    switch (which) {
      case 0: target = "/v1/jobs/" + ((step / 6) % 2 == 0 ? t.busy_job : t.graph_job); break;
      case 1: target = "/v1/scenes/" + t.scene; break;
      case 2: target = "/v1/graphs/" + t.graph; break;
      case 3:
        target = "/v1/graphs/" + t.graph + "/nodes?page_size=50";
        if (!page_token.empty()) target += "&page_token=" + page_token;
        break;
      case 4:
        if (!masks.empty()) mask = masks[static_cast<size_t>(step / 6) % masks.size()];
        target = "/v1/graphs/" + t.graph + "/nodes/" + mask;
        break;
      default: target = "/healthz"; break;
    }
    ++step;
    const auto start = Clock::now();
    const HttpReply r = client.Get(target);
    rec->latencies_ms[which].push_back(Seconds(start, Clock::now()) * 1e3);
    if (!Ok(r.status)) {
      ++rec->errors;
      if (r.status == 0) ++rec->conn_errors;
      continue;
    }
    if (which == 3) {
      const json page = Parse(r);
      if (page.is_discarded()) continue;
      page_token = page.value("next_page_token", "");
      masks.clear();
      for (const json& item : page.value("items", json::array()))
        masks.push_back(item.value("mask", t.root_mask));
    }
  }
}

LevelResult RunLevel(int port, pid_t server_pid, int clients, double seconds, int workers,
                     const Targets& t, HttpClient& control) {
  LevelResult res;
  res.clients = clients;
  res.workers = workers;
  res.busy_before = CountJobs(control).running;
  std::vector<ClientRecord> recs(static_cast<size_t>(clients));
  const HandlerHistogram h0 = ReadHandlerHistogram(control);
  const double cpu0 = ProcessCpuSeconds(server_pid);
  const std::map<int, double> threads0 = ThreadCpuSeconds(server_pid);
  const double self0 = SelfCpuSeconds();
  const auto start = Clock::now();
  const auto until =
      start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  std::vector<std::thread> threads;
  for (int i = 0; i < clients; ++i)
    threads.emplace_back(ClientLoop, port, i, std::cref(t), until, &recs[static_cast<size_t>(i)]);
  for (std::thread& th : threads)
    th.join();
  const auto end = Clock::now();
  res.seconds = Seconds(start, end);
  res.server_cpu = (ProcessCpuSeconds(server_pid) - cpu0) / res.seconds;
  res.client_cpu = (SelfCpuSeconds() - self0) / res.seconds;
  std::vector<double> deltas;
  for (const auto& [tid, cpu] : ThreadCpuSeconds(server_pid)) {
    auto it = threads0.find(tid);
    deltas.push_back(cpu - (it == threads0.end() ? 0.0 : it->second));
  }
  std::sort(deltas.rbegin(), deltas.rend());
  for (size_t i = 0; i < deltas.size() && i < static_cast<size_t>(workers); ++i)
    res.sim_cpu += deltas[i] / res.seconds;
  res.load = LoadAverage();
  HandlerStats(h0, ReadHandlerHistogram(control), &res.handler_mean_ms, &res.handler_p99_bound_ms);
  for (const ClientRecord& rec : recs) {
    for (int e = 0; e < kEndpoints; ++e) {
      res.by_endpoint_ms[e].insert(res.by_endpoint_ms[e].end(), rec.latencies_ms[e].begin(),
                                   rec.latencies_ms[e].end());
      res.latencies_ms.insert(res.latencies_ms.end(), rec.latencies_ms[e].begin(),
                              rec.latencies_ms[e].end());
    }
    res.errors += rec.errors;
    res.conn_errors += rec.conn_errors;
  }
  for (auto& v : res.by_endpoint_ms)
    std::sort(v.begin(), v.end());
  std::sort(res.latencies_ms.begin(), res.latencies_ms.end());
  res.requests = res.latencies_ms.size();
  res.busy_after = CountJobs(control).running;
  return res;
}

struct BurstResult {
  int connections = 0;
  int ok = 0;
  double max_ms = 0;
  double p50_ms = 0;
  int busy_before = 0, busy_after = 0;
};

// Runs `request(i)` on `n` threads released together by a common start signal; fills the
// burst's ok count, p50 and max latency (ms). `request` returns the HTTP status.
void FireTogether(int n, const std::function<int(int)>& request, BurstResult* res) {
  std::vector<double> lat(static_cast<size_t>(n), 0.0);
  std::vector<int> ok(static_cast<size_t>(n), 0);
  std::atomic<int> ready{0};
  std::atomic<bool> go{false};
  std::vector<std::thread> threads;
  for (int i = 0; i < n; ++i) {
    threads.emplace_back([&, i] {
      ready.fetch_add(1);
      while (!go.load())
        std::this_thread::yield();
      const auto start = Clock::now();
      const int status = request(i);
      lat[static_cast<size_t>(i)] = Seconds(start, Clock::now()) * 1e3;
      ok[static_cast<size_t>(i)] = Ok(status) ? 1 : 0;
    });
  }
  while (ready.load() < n)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  go = true;
  for (std::thread& th : threads)
    th.join();
  for (int i = 0; i < n; ++i)
    res->ok += ok[static_cast<size_t>(i)];
  std::sort(lat.begin(), lat.end());
  res->max_ms = lat.empty() ? 0 : lat.back();
  res->p50_ms = Percentile(lat, 50);
}

// `n` threads connect at once (after a common start signal), each doing one GET /healthz on a
// new connection.
BurstResult RunBurst(int port, int n, HttpClient& control) {
  BurstResult res;
  res.connections = n;
  res.busy_before = CountJobs(control).running;
  FireTogether(
      n,
      [port](int) {
        HttpClient client(port, 10.0);
        return client.Get("/healthz").status;
      },
      &res);
  res.busy_after = CountJobs(control).running;
  return res;
}

// `n` clients GET a graph that is not in the service's cache yet, all at once: how long the
// first readers of a just-finished plan wait (each miss loads the graph: nodes, layout, counts).
BurstResult RunColdStampede(int port, int n, const std::string& graph, HttpClient& control) {
  BurstResult res;
  res.connections = n;
  res.busy_before = CountJobs(control).running;
  std::vector<std::unique_ptr<HttpClient>> clients;
  for (int i = 0; i < n; ++i) {
    clients.push_back(std::make_unique<HttpClient>(port, 30.0));
    (void)clients.back()->Get("/healthz");  // connected and holding a server thread
  }
  FireTogether(
      n,
      [&](int i) {
        return clients[static_cast<size_t>(i)]->Get("/v1/graphs/" + graph).status;
      },
      &res);
  res.busy_after = CountJobs(control).running;
  return res;
}

std::vector<int> ParseList(const char* text) {
  std::vector<int> out;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(std::atoi(item.c_str()));
  return out;
}

int Fail(ServerProcess& server, const std::string& what) {
  std::fprintf(stderr, "load_bench: setup failed: %s\n--- server log ---\n%s\n", what.c_str(),
               server.log().c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 10.0;
  std::vector<int> levels = {1, 8, 32, 64};
  int workers = 2;
  int http_threads = 48;
  int burst = 200;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc) {
      seconds = std::atof(argv[++i]);
    } else if (!std::strcmp(argv[i], "--clients") && i + 1 < argc) {
      levels = ParseList(argv[++i]);
    } else if (!std::strcmp(argv[i], "--workers") && i + 1 < argc) {
      workers = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--http-threads") && i + 1 < argc) {
      http_threads = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--burst") && i + 1 < argc) {
      burst = std::atoi(argv[++i]);
    } else {
      std::fprintf(stderr,
                   "usage: load_bench [--seconds D] [--clients 1,8,32,64] [--workers W] "
                   "[--http-threads T] [--burst N]\n");
      return 2;
    }
  }
  if (seconds <= 0 || levels.empty() || workers < 1 || http_threads < 2) {
    std::fprintf(stderr, "load_bench: bad arguments\n");
    return 2;
  }

  ServerProcess server;
  const std::vector<std::string> args = {"--workers",       std::to_string(workers),
                                         "--http-threads",  std::to_string(http_threads),
                                         "--max-live-jobs", "1000"};
  if (!server.Start(args)) return Fail(server, "the server did not start");
  const int port = server.port();
  HttpClient control(port, 60.0);

  // Scenes.
  const std::string dir = std::string(DISMANTLE_SOURCE_DIR) + "/examples/";
  auto upload = [&](const std::string& file, std::string* id) {
    const HttpReply r = control.Post("/v1/scenes", ReadFile(dir + file));
    if (r.status != 201) return false;
    *id = Parse(r).value("id", "");
    return !id->empty();
  };
  Targets t;
  std::string exp3;
  if (!upload("six_stacks.json", &t.scene)) return Fail(server, "uploading six_stacks.json");
  if (!upload("experiment3.json", &exp3)) return Fail(server, "uploading experiment3.json");

  // The graph: six_stacks with optimization C. It evaluates 513,215 configurations, so the
  // budget is given explicitly (a budget of 100,000, the old default, truncates at ~6,700 nodes).
  // A second graph of the same plan stays out of the cache (never read) until the stampede test.
  const auto plan_start = Clock::now();
  auto plan_graph = [&](std::string* job_id, std::string* graph_id, std::string* state_out) {
    const HttpReply r = control.Post("/v1/scenes/" + t.scene + "/plans",
                                     R"({"optimizations":["C"],"max_configurations":1000000})");
    if (r.status != 202) return "planning six_stacks: " + std::to_string(r.status);
    *job_id = Parse(r).value("id", "");
    const auto start = Clock::now();
    for (;;) {
      const json job = Parse(control.Get("/v1/jobs/" + *job_id));
      const std::string state = job.is_discarded() ? "" : job.value("state", "");
      if (state == "succeeded" || state == "truncated") {
        *graph_id = job.value("graph", "");
        *state_out = state;
        return std::string();
      }
      if (state == "failed" || state == "cancelled" || state.empty()) {
        return "the six_stacks plan ended " + state + ": " + job.dump();
      }
      if (Seconds(start, Clock::now()) > 300) return std::string("the six_stacks plan hangs");
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  };
  std::string graph_state, cold_job, cold_graph, cold_state;
  if (std::string e = plan_graph(&t.graph_job, &t.graph, &graph_state); !e.empty()) {
    return Fail(server, e);
  }
  const double plan_s = Seconds(plan_start, Clock::now());
  if (std::string e = plan_graph(&cold_job, &cold_graph, &cold_state); !e.empty()) {
    return Fail(server, e);
  }
  // The first GET of a graph loads it into the service's cache (nodes, layout, counts).
  const auto cold_start = Clock::now();
  const json graph = Parse(control.Get("/v1/graphs/" + t.graph));
  const double cold_ms = Seconds(cold_start, Clock::now()) * 1e3;
  if (graph.is_discarded()) return Fail(server, "GET /v1/graphs/" + t.graph);
  t.root_mask = graph.value("root", "");
  const int64_t nodes = graph.value("nodes", int64_t{0});

  // Keep every worker busy: enough ~10 s experiment3 plans for the whole measurement (the jobs
  // slow down under load, so this over-provisions), topped up between levels.
  const std::string busy_body = R"({"optimizations":"none","threads":1})";
  auto submit = [&](int n) {
    for (int i = 0; i < n; ++i) {
      const HttpReply r = control.Post("/v1/scenes/" + exp3 + "/plans", busy_body);
      if (r.status != 202) return false;
    }
    return true;
  };
  const double total_s = static_cast<double>(levels.size()) * (seconds + 3.0) + 30.0;
  const int upfront = workers * (static_cast<int>(total_s / 8.0) + 2);
  if (!submit(upfront)) return Fail(server, "submitting the busy plans");
  const auto busy_start = Clock::now();
  JobCounts counts;
  while ((counts = CountJobs(control)).running < workers) {
    if (Seconds(busy_start, Clock::now()) > 60) {
      return Fail(server, "only " + std::to_string(counts.running) + " of " +
                              std::to_string(workers) + " workers started");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  {
    // A running job for GET /v1/jobs/{id} (its progress comes from the live worker state).
    const json page = Parse(control.Get("/v1/jobs?page_size=1000"));
    for (const json& job : page.value("items", json::array())) {
      if (job.value("state", "") == "running") t.busy_job = job.value("id", "");
    }
    if (t.busy_job.empty()) return Fail(server, "no running job found");
  }
  // Warm the graph cache (the first GET builds the layout and counts) and the connection.
  (void)control.Get("/v1/graphs/" + t.graph + "/nodes?page_size=1");

  std::printf("# load_bench: read latency while every worker simulates\n\n");
  std::printf(
      "server: `dismantle serve --workers %d --http-threads %d` (keep-alive timeout 5 s, "
      "100 requests per connection); machine: %u cores, load average %s\n",
      workers, http_threads, std::thread::hardware_concurrency(), LoadAverage().c_str());
  std::printf(
      "graph: six_stacks, optimization C, %lld nodes (%s), planned in %.1f s, first GET "
      "(cold graph cache) %.0f ms; busy work: experiment3 plans "
      "{\"optimizations\":\"none\",\"threads\":1}, %d submitted\n",
      static_cast<long long>(nodes), graph_state.c_str(), plan_s, cold_ms, upfront);
  std::printf(
      "each client: its own keep-alive connection, closed loop for %.0f s over GET "
      "/v1/jobs/{id}, /v1/scenes/{id}, /v1/graphs/{id}, /v1/graphs/{id}/nodes?page_size=50"
      "&page_token=..., /v1/graphs/{id}/nodes/{mask}, /healthz\n",
      seconds);
  std::printf(
      "goal: p99 <= %.0f ms and 0 errors at %d concurrent clients while every worker "
      "simulates; levels above %d clients are recorded only\n\n",
      kGoalP99Ms, kGoalClients, kGoalClients);
  std::fflush(stdout);

  std::vector<LevelResult> results;
  for (int clients : levels) {
    // Top up: keep at least `workers` queued behind the running ones.
    counts = CountJobs(control);
    if (counts.queued < workers * 2 && !submit(workers * 3)) {
      return Fail(server, "topping up the busy plans");
    }
    results.push_back(RunLevel(port, server.pid(), clients, seconds, workers, t, control));
    const LevelResult& r = results.back();
    std::fprintf(stderr, "level %d: %zu requests, p99 %.1f ms, %zu errors\n", clients, r.requests,
                 Percentile(r.latencies_ms, 99), r.errors);
  }
  const BurstResult b = RunBurst(port, burst, control);
  const BurstResult cold = RunColdStampede(port, kGoalClients, cold_graph, control);

  std::printf(
      "| clients | requests | req/s | p50 ms | p90 ms | p99 ms | max ms | errors | "
      "busy workers (before/after) | CPU: server (workers) / clients | load avg | note |\n");
  std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---:|---|\n");
  bool goal_measured = false, goal_met = false;
  for (const LevelResult& r : results) {
    const double p99 = Percentile(r.latencies_ms, 99);
    std::string note;
    if (r.clients == kGoalClients) {
      goal_measured = true;
      goal_met = p99 <= kGoalP99Ms && r.errors == 0 && r.busy_before == r.workers &&
                 r.busy_after == r.workers;
      note = goal_met ? "goal MET" : "goal MISSED";
    } else if (r.clients > kGoalClients) {
      note = "above the goal (recorded only)";
    }
    std::string errors = std::to_string(r.errors);
    if (r.conn_errors > 0) errors += " (" + std::to_string(r.conn_errors) + " conn)";
    std::printf(
        "| %d | %zu | %.0f | %.2f | %.2f | %.2f | %.2f | %s | %d/%d of %d | %.0f%% (%.0f%%) / "
        "%.0f%% | %s | %s |\n",
        r.clients, r.requests, static_cast<double>(r.requests) / r.seconds,
        Percentile(r.latencies_ms, 50), Percentile(r.latencies_ms, 90), p99,
        r.latencies_ms.empty() ? 0.0 : r.latencies_ms.back(), errors.c_str(), r.busy_before,
        r.busy_after, r.workers, r.server_cpu * 100, r.sim_cpu * 100, r.client_cpu * 100,
        r.load.c_str(), note.c_str());
  }
  // Per endpoint: where the tail comes from.
  std::printf("\n| endpoint (p50 / p99 ms) |");
  for (const LevelResult& r : results)
    std::printf(" %d clients |", r.clients);
  std::printf("\n|---|");
  for (size_t i = 0; i < results.size(); ++i)
    std::printf("---:|");
  std::printf("\n");
  for (int e = 0; e < kEndpoints; ++e) {
    std::printf("| %s |", kEndpointNames[e]);
    for (const LevelResult& r : results) {
      std::printf(" %.2f / %.2f |", Percentile(r.by_endpoint_ms[e], 50),
                  Percentile(r.by_endpoint_ms[e], 99));
    }
    std::printf("\n");
  }
  std::printf("| server handler time (mean / p99 bucket bound), /metrics |");
  for (const LevelResult& r : results)
    std::printf(" %.2f / <= %g |", r.handler_mean_ms, r.handler_p99_bound_ms);
  std::printf("\n");
  std::printf(
      "\n| connection burst | ok | p50 ms | max ms | failures | busy workers (before/after) |\n");
  std::printf("|---:|---:|---:|---:|---:|---|\n");
  std::printf(
      "| %d new connections, one GET /healthz each | %d/%d | %.1f | %.1f | %d | %d/%d of "
      "%d |\n\n",
      b.connections, b.ok, b.connections, b.p50_ms, b.max_ms, b.connections - b.ok, b.busy_before,
      b.busy_after, workers);
  std::printf(
      "| cold graph cache | ok | p50 ms | max ms | failures | busy workers (before/after) |\n");
  std::printf("|---:|---:|---:|---:|---:|---|\n");
  std::printf(
      "| %d keep-alive clients GET a graph not yet cached (%s, same plan) at once | %d/%d | %.1f | "
      "%.1f | %d | %d/%d of %d |\n\n",
      cold.connections, cold_state.c_str(), cold.ok, cold.connections, cold.p50_ms, cold.max_ms,
      cold.connections - cold.ok, cold.busy_before, cold.busy_after, workers);
  if (goal_measured) {
    std::printf("goal (p99 <= %.0f ms, 0 errors, %d clients, every worker busy): %s\n", kGoalP99Ms,
                kGoalClients, goal_met ? "MET" : "MISSED");
  } else {
    std::printf("goal: not measured (no level with %d clients)\n", kGoalClients);
  }
  std::fflush(stdout);

  // Clean up: cancel what is left, then a graceful stop.
  counts = CountJobs(control);
  for (const std::string& id : counts.live)
    (void)control.Post("/v1/jobs/" + id + ":cancel", "");
  const int code = server.Stop(15, 60.0);
  if (code != 0) std::fprintf(stderr, "load_bench: the server exited with %d on SIGTERM\n", code);
  return 0;
}
