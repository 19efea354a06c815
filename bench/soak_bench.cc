// Soak (issue 15): crash safety of the real `dismantle serve` under load. Starts the server on
// port 0 with a database in a temporary folder, runs a few client threads that upload scenes
// (examples/tower.json, overhang.json, experiment1.json, six_stacks.json), submit small plans on
// them (some with an Idempotency-Key, some replayed), cancel some jobs and read (jobs, graphs,
// nodes, lists, scenes, event streams, /healthz, /readyz), and kill -9 the server N times at
// seeded random moments, restarting it on the same database each time (the port changes; the
// clients follow it and retry keyed plans whose answer was lost). After the last restart the
// clients stop, the server runs until every accepted job (answered 202) is final, and the
// program counts: accepted jobs lost, jobs never ending, per-state counts, graphs that do not
// read back, and, on the database after a graceful stop (read-only), PRAGMA integrity_check,
// PRAGMA foreign_key_check and row checks. integrity_check also runs after every kill.
//   soak_bench [--kills N] [--seed S] [--clients C] [--workers W] [--min-interval-ms A]
//              [--max-interval-ms B] [--max-queue Q] [--settle-timeout-s T] [--quick]
//              [--keep DIR]
// Prints a markdown table. Exit code 0 when nothing accepted was lost, every job ended, no row
// is corrupt and every restart worked; 1 otherwise; 2 for bad arguments or a failed setup.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/support/http_client.h"
#include "tests/support/server_process.h"
#include "tests/support/sql_rows.h"

namespace {

using dismantle::testing::HttpClient;
using dismantle::testing::HttpReply;
using dismantle::testing::ServerProcess;
using dismantle::testing::Sql;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr int kMaxAttempts = 3;  // db::StoreOptions::max_attempts, as `dismantle serve` uses it
constexpr const char* kWorkerLost = "urn:dismantle:problem:worker-lost";
// docs/http-api.md: "a running job stops within a second and ends cancelled"; a running job
// that ends otherwise later than this after an acknowledged cancel ignored it.
constexpr int64_t kCancelWithinMs = 1500;

struct Options {
  int kills = 100;
  uint64_t seed = 1;
  int clients = 3;
  int workers = 2;
  // Time from a restart (the port printed) to the next kill, uniform in [min, max].
  int min_interval_ms = 200;
  int max_interval_ms = 7000;
  // A client holds back new plans while the server reports more queued jobs than this.
  int max_queue = 6;
  double settle_timeout_s = 300.0;
  std::string keep_dir;  // copy the database and the server log here at the end
};

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

void SleepMs(int ms) {
  std::this_thread::sleep_for(std::chrono::milliseconds(ms));
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// The answer's JSON object; an empty object if the body is not one.
json Parse(const HttpReply& r) {
  json j = json::parse(r.body, nullptr, false);
  return j.is_object() ? j : json::object();
}

bool IsFinal(const std::string& state) {
  return state == "succeeded" || state == "failed" || state == "cancelled" || state == "truncated";
}

int64_t UnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// "2026-12-13T17:40:00.123Z" as Unix ms; 0 if it is not such a time.
int64_t ParseTimeMs(const json& value) {
  if (!value.is_string()) return 0;
  std::tm tm{};
  int ms = 0;
  if (std::sscanf(value.get<std::string>().c_str(), "%d-%d-%dT%d:%d:%d.%dZ", &tm.tm_year,
                  &tm.tm_mon, &tm.tm_mday, &tm.tm_hour, &tm.tm_min, &tm.tm_sec, &ms) < 6) {
    return 0;
  }
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  return static_cast<int64_t>(timegm(&tm)) * 1000 + ms;
}

// An example scene the clients upload, and the plans they ask of it (each small: a fraction of
// a second to about two seconds on one thread).
struct SceneKind {
  const char* file;
  std::vector<const char*> plans;
};

const std::vector<SceneKind>& SceneKinds() {
  static const std::vector<SceneKind> kinds = {
      {"tower.json",
       {R"({"optimizations":["C"],"threads":1})", R"({"optimizations":"none","threads":1})",
        R"({"goal":"sequence","threads":1,"time_limit_s":2})"}},
      {"overhang.json",
       {R"({"optimizations":["A","B","C","D"],"threads":1})",
        R"({"goal":"removable","threads":1,"time_limit_s":2})"}},
      {"experiment1.json",
       {R"({"optimizations":["C"],"threads":1,"time_limit_s":1.5})",
        R"({"optimizations":["A","B","C","D"],"threads":2,)"
        R"("max_configurations":300,"time_limit_s":2})"}},
      {"six_stacks.json",
       {R"({"optimizations":["C"],"threads":1,"max_configurations":400,"time_limit_s":2})",
        R"({"goal":"sequence","threads":1,"time_limit_s":1})"}},
  };
  return kinds;
}

// A job the server acknowledged with 202, as the client sent it.
struct Accepted {
  std::string id;
  std::string scene;
  std::string body;
  std::string key;  // "" without Idempotency-Key
};

// A cancel the server acknowledged, with the job's state in its answer.
struct Cancel {
  std::string id;
  std::string state_in_answer;
  int64_t at_ms = 0;  // when the answer came (Unix ms)
};

// A scene the server stored (201), with the example it came from.
struct StoredScene {
  std::string id;
  size_t kind = 0;
};

// What the clients and the killer share. The server is "down" while `down_seq` is odd: the
// killer makes it odd before the kill -9 and even again once the restarted server answers
// /healthz, so a request that fails while `down_seq` changed is known to have met a kill.
struct Shared {
  std::atomic<int> port{0};
  std::atomic<uint64_t> down_seq{0};
  std::atomic<bool> stop{false};
  std::atomic<int> queued{0};  // last /readyz answer

  std::mutex mu;
  std::vector<Accepted> jobs;
  std::set<std::string> job_ids;
  std::vector<StoredScene> scenes;          // plan scenes (never deleted)
  std::vector<std::string> deleted_scenes;  // answered 204 to DELETE
  std::vector<std::string> graphs;          // graph ids seen in job answers
  std::vector<Cancel> cancels;

  // Counters, summed over clients.
  std::atomic<long> requests{0};
  std::atomic<long> failed_down{0};  // no answer, and a kill happened meanwhile
  std::atomic<long> failed_up{0};    // no answer although no kill happened: a real failure
  std::atomic<long> status_5xx{0};
  std::atomic<long> status_429{0};
  std::atomic<long> status_other{0};  // an unexpected 4xx
  std::atomic<long> plans_posted{0};
  std::atomic<long> plans_held_back{0};
  std::atomic<long> keyed_posts{0};
  std::atomic<long> keyed_retries{0};  // keyed plans sent again after a lost answer
  std::atomic<long> replays{0};        // keyed plans sent again on purpose
  std::atomic<long> idempotency_violations{0};
  std::atomic<long> accepted_404_during_run{0};  // GET of an accepted job answered 404
  std::atomic<long> scenes_posted{0};
  std::atomic<long> scenes_deleted{0};
  std::atomic<long> event_streams{0};
  std::atomic<long> event_streams_done{0};
  std::mutex notes_mu;
  std::vector<std::string> notes;  // the first anomalies, verbatim

  void Note(const std::string& text) {
    std::lock_guard<std::mutex> lock(notes_mu);
    if (notes.size() < 20) notes.push_back(text);
  }
};

// One load client: its own keep-alive connection, reopened on the new port after a restart.
class Client {
 public:
  Client(Shared& shared, int index, uint64_t seed, int max_queue)
      : s_(shared), index_(index), rng_(seed), max_queue_(max_queue) {}

  void Run() {
    while (!s_.stop.load()) {
      Step();
      SleepMs(std::uniform_int_distribution<int>(5, 60)(rng_));
    }
    // Resolve the keyed plans whose answer was lost (the server is up now).
    for (int round = 0; round < 3 && !pending_.empty(); ++round) {
      RetryPending();
    }
  }

 private:
  struct Keyed {
    std::string scene, body, key;
  };

  // Sends one request when the server is up; status 0 if there was no answer.
  HttpReply Call(const std::string& method, const std::string& target, const std::string& body = "",
                 const std::vector<std::string>& headers = {}) {
    uint64_t seq = s_.down_seq.load();
    while (seq % 2 == 1 || s_.port.load() == 0) {
      if (s_.stop.load() && seq % 2 == 1) return HttpReply{};
      SleepMs(10);
      seq = s_.down_seq.load();
    }
    const int port = s_.port.load();
    if (!http_ || port != port_) {
      http_ = std::make_unique<HttpClient>(port, 10.0);
      port_ = port;
    }
    std::vector<std::string> h = headers;
    if (!body.empty() || method == "POST") h.insert(h.begin(), "Content-Type: application/json");
    const HttpReply r = http_->Request(method, target, body, h);
    ++s_.requests;
    if (r.status == 0) {
      if (s_.down_seq.load() != seq) {
        ++s_.failed_down;
      } else {
        ++s_.failed_up;
        s_.Note("no answer while the server was up: " + method + " " + target);
      }
    } else if (r.status >= 500) {
      ++s_.status_5xx;
      s_.Note(method + " " + target + " -> " + std::to_string(r.status) + " " + r.body);
    } else if (r.status == 429) {
      ++s_.status_429;
    }
    return r;
  }

  void Unexpected(const std::string& what, const HttpReply& r) {
    if (r.status == 0 || r.status >= 500 || r.status == 429) return;  // counted in Call
    ++s_.status_other;
    s_.Note(what + " -> " + std::to_string(r.status) + " " + r.body.substr(0, 300));
  }

  int Pick(int n) { return std::uniform_int_distribution<int>(0, n - 1)(rng_); }

  void Step() {
    // Weights of the actions, in the order of the switch below.
    static const std::vector<int> kWeights = {6, 3, 30, 5, 6, 16, 8, 5, 3, 3, 4, 2, 3};
    std::discrete_distribution<int> action(kWeights.begin(), kWeights.end());
    if (!pending_.empty() && Pick(4) == 0) {
      RetryPending();
      return;
    }
    switch (action(rng_)) {
      case 0: PostScene(false); break;
      case 1: PostScene(true); break;
      case 2: PostPlan(); break;
      case 3: ReplayPlan(); break;
      case 4: CancelJob(); break;
      case 5: GetJob(); break;
      case 6: GetGraph(); break;
      case 7: ListJobs(); break;
      case 8: (void)Call("GET", "/v1/scenes?page_size=20"); break;
      case 9: GetScene(); break;
      case 10: Ready(); break;
      case 11: Events(); break;
      default: (void)Call("GET", "/healthz"); break;
    }
  }

  // Uploads an example; an ephemeral one is deleted again at once (it never has jobs).
  void PostScene(bool ephemeral) {
    const size_t kind = static_cast<size_t>(Pick(static_cast<int>(SceneKinds().size())));
    const std::string text =
        ReadFile(std::string(DISMANTLE_SOURCE_DIR) + "/examples/" + SceneKinds()[kind].file);
    ++s_.scenes_posted;
    const HttpReply r = Call("POST", "/v1/scenes", text);
    if (r.status != 201) {
      Unexpected("POST /v1/scenes", r);
      return;
    }
    const std::string id = Parse(r).value("id", "");
    if (!ephemeral) {
      std::lock_guard<std::mutex> lock(s_.mu);
      s_.scenes.push_back({id, kind});
      return;
    }
    const HttpReply d = Call("DELETE", "/v1/scenes/" + id);
    if (d.status == 204) {
      ++s_.scenes_deleted;
      std::lock_guard<std::mutex> lock(s_.mu);
      s_.deleted_scenes.push_back(id);
    } else {
      Unexpected("DELETE /v1/scenes/{new}", d);
      // Not deleted (or not known): it stays a scene that must be there.
      std::lock_guard<std::mutex> lock(s_.mu);
      if (d.status != 0) s_.scenes.push_back({id, kind});
    }
  }

  bool RandomScene(StoredScene* scene) {
    std::lock_guard<std::mutex> lock(s_.mu);
    if (s_.scenes.empty()) return false;
    *scene = s_.scenes[static_cast<size_t>(Pick(static_cast<int>(s_.scenes.size())))];
    return true;
  }

  // Records a 202 answer to a plan; returns the job id ("" if the answer is not a job).
  std::string Record(const HttpReply& r, const std::string& scene, const std::string& body,
                     const std::string& key) {
    const json job = Parse(r);
    const std::string id = job.is_object() ? job.value("id", "") : "";
    if (id.empty()) {
      s_.Note("202 without a job id: " + r.body.substr(0, 200));
      return id;
    }
    std::lock_guard<std::mutex> lock(s_.mu);
    if (s_.job_ids.insert(id).second) s_.jobs.push_back({id, scene, body, key});
    return id;
  }

  void PostPlan() {
    if (s_.queued.load() > max_queue_) {
      ++s_.plans_held_back;
      Ready();
      return;
    }
    StoredScene scene;
    if (!RandomScene(&scene)) return;
    const auto& plans = SceneKinds()[scene.kind].plans;
    const std::string body = plans[static_cast<size_t>(Pick(static_cast<int>(plans.size())))];
    std::string key;
    std::vector<std::string> headers;
    if (Pick(5) < 2) {
      key = "soak-c" + std::to_string(index_) + "-" + std::to_string(++keys_);
      headers.push_back("Idempotency-Key: " + key);
      ++s_.keyed_posts;
    }
    ++s_.plans_posted;
    const HttpReply r = Call("POST", "/v1/scenes/" + scene.id + "/plans", body, headers);
    if (r.status == 202) {
      const std::string id = Record(r, scene.id, body, key);
      if (!key.empty()) keyed_[key] = id;
      if (!key.empty()) sent_.push_back({scene.id, body, key});
      // A few queued jobs more (the workers are busy) count as queued until the next /readyz.
      s_.queued.fetch_add(1);
    } else if (r.status == 0 && !key.empty()) {
      // The answer was lost (a kill): the job may or may not be stored; ask again with the key.
      pending_.push_back({scene.id, body, key});
    } else {
      Unexpected("POST plan", r);
    }
  }

  void RetryPending() {
    std::vector<Keyed> left;
    for (const Keyed& k : pending_) {
      ++s_.keyed_retries;
      const HttpReply r =
          Call("POST", "/v1/scenes/" + k.scene + "/plans", k.body, {"Idempotency-Key: " + k.key});
      if (r.status == 202) {
        keyed_[k.key] = Record(r, k.scene, k.body, k.key);
        sent_.push_back(k);
      } else if (r.status == 0) {
        left.push_back(k);
      } else {
        Unexpected("POST plan (retry of a lost answer)", r);
      }
    }
    pending_ = left;
  }

  // The same key and body again: the same job, whatever happened in between.
  void ReplayPlan() {
    if (sent_.empty()) return;
    const Keyed& k = sent_[static_cast<size_t>(Pick(static_cast<int>(sent_.size())))];
    ++s_.replays;
    const HttpReply r =
        Call("POST", "/v1/scenes/" + k.scene + "/plans", k.body, {"Idempotency-Key: " + k.key});
    if (r.status == 0) return;
    const json job = Parse(r);
    const std::string id = job.is_object() ? job.value("id", "") : "";
    if (r.status != 202 || id != keyed_[k.key]) {
      ++s_.idempotency_violations;
      s_.Note("replay of key " + k.key + " (job " + keyed_[k.key] + ") -> " +
              std::to_string(r.status) + " " + r.body.substr(0, 300));
    }
  }

  bool RecentJob(Accepted* job, size_t window) {
    std::lock_guard<std::mutex> lock(s_.mu);
    if (s_.jobs.empty()) return false;
    const size_t n = std::min(window, s_.jobs.size());
    *job = s_.jobs[s_.jobs.size() - 1 - static_cast<size_t>(Pick(static_cast<int>(n)))];
    return true;
  }

  void CancelJob() {
    Accepted job;
    if (!RecentJob(&job, 6)) return;
    const HttpReply r = Call("POST", "/v1/jobs/" + job.id + ":cancel");
    if (r.status == 200 || r.status == 202) {
      const json answer = Parse(r);
      std::lock_guard<std::mutex> lock(s_.mu);
      s_.cancels.push_back({job.id, answer.value("state", ""), UnixMs()});
    } else {
      Unexpected("POST /v1/jobs/{id}:cancel", r);
    }
  }

  void GetJob() {
    Accepted job;
    if (!RecentJob(&job, Pick(3) == 0 ? 100000 : 30)) return;
    const HttpReply r = Call("GET", "/v1/jobs/" + job.id);
    if (r.status == 404) {
      ++s_.accepted_404_during_run;
      s_.Note("GET of accepted job " + job.id + " -> 404");
      return;
    }
    if (r.status != 200) {
      Unexpected("GET /v1/jobs/{id}", r);
      return;
    }
    const json j = Parse(r);
    if (j.is_object() && j["graph"].is_string()) {
      std::lock_guard<std::mutex> lock(s_.mu);
      s_.graphs.push_back(j["graph"].get<std::string>());
    }
  }

  // A graph, then a page of its nodes, then one of those nodes by mask.
  void GetGraph() {
    std::string graph;
    {
      std::lock_guard<std::mutex> lock(s_.mu);
      if (s_.graphs.empty()) return;
      graph = s_.graphs[static_cast<size_t>(Pick(static_cast<int>(s_.graphs.size())))];
    }
    const HttpReply r = Call("GET", "/v1/graphs/" + graph);
    if (r.status != 200) {
      Unexpected("GET /v1/graphs/{id}", r);
      return;
    }
    const HttpReply n = Call("GET", "/v1/graphs/" + graph + "/nodes?page_size=20");
    if (n.status != 200) {
      Unexpected("GET /v1/graphs/{id}/nodes", n);
      return;
    }
    const json items = Parse(n).value("items", json::array());
    if (items.empty() || !items[0].is_object()) return;
    const json& node = items[static_cast<size_t>(Pick(static_cast<int>(items.size())))];
    const std::string mask = node.value("mask", "");
    const HttpReply one = Call("GET", "/v1/graphs/" + graph + "/nodes/" + mask);
    if (one.status != 200) Unexpected("GET /v1/graphs/{id}/nodes/{mask}", one);
  }

  void ListJobs() {
    std::string target = "/v1/jobs?page_size=50";
    StoredScene scene;
    if (Pick(2) == 0 && RandomScene(&scene)) target += "&scene=" + scene.id;
    const HttpReply r = Call("GET", target);
    if (r.status != 200) Unexpected("GET " + target, r);
  }

  void GetScene() {
    StoredScene scene;
    if (!RandomScene(&scene)) return;
    const HttpReply r = Call("GET", "/v1/scenes/" + scene.id);
    if (r.status != 200) Unexpected("GET /v1/scenes/{id}", r);
  }

  void Ready() {
    const HttpReply r = Call("GET", "/readyz");
    if (r.status == 200) s_.queued = Parse(r).value("queued", 0);
  }

  // A short event stream on its own connection (it holds a server thread while open).
  void Events() {
    Accepted job;
    if (!RecentJob(&job, 10)) return;
    const int port = s_.port.load();
    if (port == 0 || s_.down_seq.load() % 2 == 1) return;
    ++s_.event_streams;
    HttpClient stream(port, 2.0);
    const auto events = stream.Events("/v1/jobs/" + job.id + "/events", "done", 2.0);
    if (!events.empty() && events.back().first == "done") ++s_.event_streams_done;
  }

  Shared& s_;
  int index_;
  std::mt19937_64 rng_;
  int max_queue_;
  std::unique_ptr<HttpClient> http_;
  int port_ = 0;
  long keys_ = 0;
  std::vector<Keyed> sent_;     // keyed plans answered 202
  std::vector<Keyed> pending_;  // keyed plans whose answer was lost
  std::map<std::string, std::string> keyed_;
};

std::string Joined(const std::vector<std::string>& rows) {
  std::string out;
  for (const std::string& r : rows)
    out += (out.empty() ? "" : "; ") + r;
  return out;
}

// A count query's number, or -1 (with the error in `error`) if it failed.
long Count(const std::string& db, const std::string& sql, std::string* error) {
  const auto rows = Sql(db, sql);
  if (rows.size() != 1 || rows[0].rfind("error: ", 0) == 0) {
    *error = Joined(rows);
    return -1;
  }
  return std::atol(rows[0].c_str());
}

// Row checks after the run: each counts rows that break an invariant of the store.
struct RowCheck {
  const char* what;
  const char* sql;
};

const std::vector<RowCheck>& RowChecks() {
  static const std::vector<RowCheck> checks = {
      {"jobs in no state of the state machine",
       "SELECT count(*) FROM jobs WHERE state NOT IN ('queued','running','succeeded','failed',"
       "'cancelled','truncated')"},
      {"final jobs without finished_at",
       "SELECT count(*) FROM jobs WHERE state IN ('succeeded','failed','cancelled','truncated') "
       "AND finished_at_ms = 0"},
      {"jobs with attempts outside 0..3",
       "SELECT count(*) FROM jobs WHERE attempts < 0 OR attempts > 3"},
      {"succeeded or truncated jobs never started",
       "SELECT count(*) FROM jobs WHERE state IN ('succeeded','truncated') AND (attempts = 0 OR "
       "started_at_ms = 0)"},
      {"failed jobs without an error document",
       "SELECT count(*) FROM jobs WHERE state = 'failed' AND error_json = ''"},
      {"graph plans succeeded or truncated without their graph",
       "SELECT count(*) FROM jobs j WHERE j.kind = 'plan' AND j.state IN ('succeeded','truncated') "
       "AND json_extract(j.request_json, '$.goal') = 'graph' AND (j.graph_id IS NULL OR NOT "
       "EXISTS (SELECT 1 FROM graphs g WHERE g.id = j.graph_id))"},
      {"goal plans succeeded without a result",
       "SELECT count(*) FROM jobs WHERE kind = 'plan' AND state = 'succeeded' AND "
       "json_extract(request_json, '$.goal') <> 'graph' AND result_json = ''"},
      {"graphs whose job does not name them",
       "SELECT count(*) FROM graphs g JOIN jobs j ON j.id = g.job_id WHERE j.graph_id IS NOT "
       "g.id"},
      {"graphs with a node blob of the wrong size",
       "SELECT count(*) FROM graphs WHERE length(nodes) <> 9 * node_count"},
      {"jobs with a JSON document that does not parse",
       "SELECT count(*) FROM jobs WHERE NOT json_valid(request_json) OR (progress_json <> '' AND "
       "NOT json_valid(progress_json)) OR (summary_json <> '' AND NOT json_valid(summary_json)) "
       "OR (result_json <> '' AND NOT json_valid(result_json)) OR (error_json <> '' AND NOT "
       "json_valid(error_json))"},
      {"scenes or graphs with a JSON document that does not parse",
       "SELECT (SELECT count(*) FROM scenes WHERE NOT json_valid(json)) + (SELECT count(*) FROM "
       "graphs WHERE NOT json_valid(summary_json))"},
  };
  return checks;
}

// Every job on the server by id (GET /v1/jobs, every page); false if a page failed.
bool ListAllJobs(HttpClient& http, std::map<std::string, json>* out) {
  out->clear();
  std::string token;
  for (int guard = 0; guard < 10000; ++guard) {
    std::string target = "/v1/jobs?page_size=1000";
    if (!token.empty()) target += "&page_token=" + token;
    const HttpReply r = http.Get(target);
    if (r.status != 200) return false;
    const json page = Parse(r);
    if (!page.contains("items")) return false;
    for (const json& job : page.value("items", json::array()))
      (*out)[job.value("id", "")] = job;
    token = page.value("next_page_token", "");
    if (token.empty()) return true;
  }
  return false;
}

// Waits for /healthz 200 on the server's port; the seconds it took, or -1.
double WaitHealthy(ServerProcess& server, double timeout_s) {
  const auto start = Clock::now();
  HttpClient http(server.port(), 2.0);
  while (Seconds(start, Clock::now()) < timeout_s) {
    if (http.Get("/healthz").status == 200) return Seconds(start, Clock::now());
    SleepMs(5);
  }
  return -1;
}

void Usage() {
  std::fprintf(stderr,
               "usage: soak_bench [--kills N] [--seed S] [--clients C] [--workers W] "
               "[--min-interval-ms A] [--max-interval-ms B] [--max-queue Q] "
               "[--settle-timeout-s T] [--quick] [--keep DIR]\n");
}

bool ParseArgs(int argc, char** argv, Options* o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--quick") {
      o->kills = 10;
    } else if (a == "--kills" && has_value) {
      o->kills = std::atoi(argv[++i]);
    } else if (a == "--seed" && has_value) {
      o->seed = std::strtoull(argv[++i], nullptr, 10);
    } else if (a == "--clients" && has_value) {
      o->clients = std::atoi(argv[++i]);
    } else if (a == "--workers" && has_value) {
      o->workers = std::atoi(argv[++i]);
    } else if (a == "--min-interval-ms" && has_value) {
      o->min_interval_ms = std::atoi(argv[++i]);
    } else if (a == "--max-interval-ms" && has_value) {
      o->max_interval_ms = std::atoi(argv[++i]);
    } else if (a == "--max-queue" && has_value) {
      o->max_queue = std::atoi(argv[++i]);
    } else if (a == "--settle-timeout-s" && has_value) {
      o->settle_timeout_s = std::atof(argv[++i]);
    } else if (a == "--keep" && has_value) {
      o->keep_dir = argv[++i];
    } else {
      return false;
    }
  }
  return o->kills >= 0 && o->clients >= 1 && o->workers >= 1 && o->min_interval_ms >= 0 &&
         o->max_interval_ms >= o->min_interval_ms && o->settle_timeout_s > 0;
}

// Copies the database (with its WAL) and the server's log to `dir`.
void Keep(const ServerProcess& server, const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  for (const char* suffix : {"", "-wal", "-shm"}) {
    const std::string from = server.db_path() + suffix;
    if (fs::exists(from)) {
      fs::copy_file(from, fs::path(dir) / (std::string("dismantle.db") + suffix),
                    fs::copy_options::overwrite_existing, ec);
    }
  }
  fs::copy_file(fs::path(server.dir()) / "stderr", fs::path(dir) / "server.log",
                fs::copy_options::overwrite_existing, ec);
  std::fprintf(stderr, "soak_bench: database and server log copied to %s\n", dir.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  if (!ParseArgs(argc, argv, &opt)) {
    Usage();
    return 2;
  }
  const auto t0 = Clock::now();
  ServerProcess server;
  // Jobs' starts and ends in the log (kept on a failure), not every request.
  const std::vector<std::string> args = {"--workers", std::to_string(opt.workers), "--log-level",
                                         "info", "--no-access-log"};
  if (!server.Start(args) || WaitHealthy(server, 30) < 0) {
    std::fprintf(stderr, "soak_bench: the server did not start\n%s\n", server.log().c_str());
    return 2;
  }
  Shared shared;
  {
    // One scene of each kind before the clients start, so that plans begin at once.
    HttpClient http(server.port(), 30.0);
    for (size_t k = 0; k < SceneKinds().size(); ++k) {
      const HttpReply r = http.Post("/v1/scenes", ReadFile(std::string(DISMANTLE_SOURCE_DIR) +
                                                           "/examples/" + SceneKinds()[k].file));
      const std::string id = Parse(r).value("id", "");
      if (r.status != 201 || id.empty()) {
        std::fprintf(stderr, "soak_bench: uploading %s: %d %s\n", SceneKinds()[k].file, r.status,
                     r.body.c_str());
        return 2;
      }
      shared.scenes.push_back({id, k});
    }
  }
  shared.port = server.port();

  std::vector<std::unique_ptr<Client>> clients;
  std::vector<std::thread> threads;
  for (int i = 0; i < opt.clients; ++i) {
    clients.push_back(std::make_unique<Client>(shared, i, opt.seed * 1000003 + i, opt.max_queue));
    threads.emplace_back(&Client::Run, clients.back().get());
  }

  // The kills. Each waits a seeded random time after the previous restart printed its port.
  std::mt19937_64 rng(opt.seed);
  std::uniform_int_distribution<int> interval(opt.min_interval_ms, opt.max_interval_ms);
  int kills = 0, restarts = 0, restart_failures = 0, integrity_failures_after_kill = 0;
  int kills_with_running = 0;
  long running_at_kills = 0;
  double restart_max_s = 0, restart_sum_s = 0;
  std::string first_integrity_failure;
  bool server_gone = false;
  for (int k = 0; k < opt.kills && !server_gone; ++k) {
    SleepMs(interval(rng));
    shared.down_seq.fetch_add(1);  // odd: going down
    const int code = server.Stop(SIGKILL);
    shared.port = 0;
    ++kills;
    if (code != 128 + SIGKILL) {
      shared.Note("kill " + std::to_string(k + 1) + ": the server had exited already with " +
                  std::to_string(code));
    }
    // The database as the dead process left it: intact, and the jobs it was running.
    const auto check = Sql(server.db_path(), "PRAGMA integrity_check");
    if (Joined(check) != "ok") {
      ++integrity_failures_after_kill;
      if (first_integrity_failure.empty()) {
        first_integrity_failure = "after kill " + std::to_string(k + 1) + ": " + Joined(check);
      }
    }
    std::string err;
    const long running =
        Count(server.db_path(), "SELECT count(*) FROM jobs WHERE state = 'running'", &err);
    if (running > 0) {
      ++kills_with_running;
      running_at_kills += running;
    }
    const auto start = Clock::now();
    bool up = false;
    for (int attempt = 0; attempt < 3 && !up; ++attempt) {
      const bool started = server.Start(args);
      up = started && WaitHealthy(server, 30) >= 0;
      if (!up) {
        ++restart_failures;
        shared.Note("restart after kill " + std::to_string(k + 1) + " failed (attempt " +
                    std::to_string(attempt + 1) + "): " +
                    (started ? "no /healthz 200 within 30 s"
                     : server.failed_start_status() < 0
                         ? "no port printed within 20 s"
                         : "exited with status " + std::to_string(server.failed_start_status())));
        if (server.pid() > 0) server.Stop(SIGKILL);
      }
    }
    if (!up) {
      std::fprintf(stderr, "soak_bench: the server does not restart\n%s\n", server.log().c_str());
      server_gone = true;
      break;
    }
    ++restarts;
    const double took = Seconds(start, Clock::now());
    restart_sum_s += took;
    restart_max_s = std::max(restart_max_s, took);
    shared.port = server.port();
    shared.down_seq.fetch_add(1);  // even: up
    std::fprintf(stderr, "kill %d/%d: %ld running job(s) interrupted, up again in %.2f s\n", k + 1,
                 opt.kills, running, took);
  }
  const double load_s = Seconds(t0, Clock::now());

  // The load stops; keyed plans whose answer was lost are asked for once more.
  shared.stop = true;
  for (std::thread& t : threads)
    t.join();

  // Settle: the server runs until every accepted job is final.
  std::vector<Accepted> accepted;
  {
    std::lock_guard<std::mutex> lock(shared.mu);
    accepted = shared.jobs;
  }
  std::map<std::string, json> found;
  const auto settle_start = Clock::now();
  bool listed = false;
  if (!server_gone) {
    HttpClient http(server.port(), 60.0);
    for (;;) {
      listed = ListAllJobs(http, &found);
      bool all_final = listed;
      for (const Accepted& a : accepted) {
        auto it = found.find(a.id);
        if (it != found.end() && !IsFinal(it->second.value("state", ""))) all_final = false;
      }
      if (all_final || Seconds(settle_start, Clock::now()) > opt.settle_timeout_s) break;
      SleepMs(500);
    }
  }
  const double settle_s = Seconds(settle_start, Clock::now());

  // The count, through the API.
  long lost = 0, never_ending = 0, worker_lost = 0, failed_other = 0, graphs_checked = 0;
  long graphs_bad = 0, results_bad = 0, scenes_lost = 0, deleted_back = 0;
  long cancel_queued_not_cancelled = 0, cancel_running_not_cancelled = 0, cancels_on_live = 0;
  long cancel_ignored = 0;
  int64_t cancel_ignored_max_ms = 0;
  std::map<std::string, long> states;
  std::map<int, long> attempts;
  long unacknowledged = 0;
  std::vector<std::string> lost_ids, never_ids;
  std::vector<StoredScene> scenes;
  std::vector<std::string> deleted;
  std::vector<Cancel> cancels;
  {
    std::lock_guard<std::mutex> lock(shared.mu);
    scenes = shared.scenes;
    deleted = shared.deleted_scenes;
    cancels = shared.cancels;
  }
  if (!server_gone) {
    HttpClient http(server.port(), 60.0);
    std::set<std::string> accepted_ids;
    for (const Accepted& a : accepted) {
      accepted_ids.insert(a.id);
      auto it = found.find(a.id);
      json job;
      if (it != found.end()) {
        job = it->second;
      } else {
        // Not in the listing (or the listing failed): ask for the job itself.
        const HttpReply r = http.Get("/v1/jobs/" + a.id);
        if (r.status == 200) job = Parse(r);
      }
      if (!job.is_object()) {
        ++lost;
        if (lost_ids.size() < 10) lost_ids.push_back(a.id);
        continue;
      }
      const std::string state = job.value("state", "");
      ++states[state];
      ++attempts[job.value("attempts", -1)];
      if (!IsFinal(state)) {
        ++never_ending;
        if (never_ids.size() < 10) never_ids.push_back(a.id + " (" + state + ")");
        continue;
      }
      if (state == "failed") {
        const bool lost_worker =
            job["error"].is_object() && job["error"].value("type", "") == kWorkerLost;
        ++(lost_worker ? worker_lost : failed_other);
        if (!lost_worker) shared.Note("job " + a.id + " failed: " + job["error"].dump());
        if (lost_worker && job.value("attempts", 0) != kMaxAttempts) {
          shared.Note("job " + a.id + " failed as worker-lost after " +
                      std::to_string(job.value("attempts", 0)) + " attempts");
        }
      }
      // Every finished plan reads back: its graph with every node, or its result.
      if (state == "succeeded" || state == "truncated") {
        const json request = json::parse(a.body, nullptr, false);
        const bool graph_goal = request.value("goal", "graph") == "graph";
        if (graph_goal) {
          ++graphs_checked;
          const std::string gid = job["graph"].is_string() ? job["graph"].get<std::string>() : "";
          const json graph = gid.empty() ? json() : Parse(http.Get("/v1/graphs/" + gid));
          long nodes = 0;
          bool ok = graph.is_object() && graph.value("id", "") == gid;
          std::string token;
          while (ok) {
            std::string target = "/v1/graphs/" + gid + "/nodes?page_size=1000";
            if (!token.empty()) target += "&page_token=" + token;
            const HttpReply r = http.Get(target);
            const json page = Parse(r);
            if (r.status != 200 || !page.is_object()) {
              ok = false;
              break;
            }
            nodes += static_cast<long>(page.value("items", json::array()).size());
            token = page.value("next_page_token", "");
            if (token.empty()) break;
          }
          if (ok) ok = nodes == graph.value("nodes", -1L);
          if (ok && state == "succeeded" && job["summary"].is_object()) {
            ok = job["summary"].value("stable_configurations", -1L) == nodes;
          }
          if (!ok) {
            ++graphs_bad;
            shared.Note("job " + a.id + " (" + state + "): graph '" + gid + "' does not read back");
          }
        } else if (state == "succeeded") {
          const json full = Parse(http.Get("/v1/jobs/" + a.id));
          if (!full.is_object() || !full["result"].is_object()) {
            ++results_bad;
            shared.Note("job " + a.id + " (goal): no result");
          }
        }
      }
    }
    for (const auto& [id, job] : found)
      if (!accepted_ids.count(id)) ++unacknowledged;
    // Acknowledged cancels: a job cancelled while queued stays cancelled; a running one should
    // end cancelled unless it finished first.
    for (const Cancel& c : cancels) {
      auto it = found.find(c.id);
      if (it == found.end()) continue;
      const std::string state = it->second.value("state", "");
      if (c.state_in_answer == "cancelled" && state != "cancelled") {
        ++cancel_queued_not_cancelled;
        shared.Note("job " + c.id + " answered cancelled, now " + state);
      }
      if (c.state_in_answer == "running" || c.state_in_answer == "queued") {
        ++cancels_on_live;
        if (state != "cancelled") {
          ++cancel_running_not_cancelled;
          const int64_t lag = ParseTimeMs(it->second["finished_at"]) - c.at_ms;
          cancel_ignored_max_ms = std::max(cancel_ignored_max_ms, lag);
          if (lag > kCancelWithinMs) {
            ++cancel_ignored;
            shared.Note("job " + c.id + ": cancel answered '" + c.state_in_answer + "', ended " +
                        state + " " + std::to_string(lag) + " ms later (attempts " +
                        std::to_string(it->second.value("attempts", 0)) + ")");
          }
        }
      }
    }
    for (const StoredScene& sc : scenes) {
      if (http.Get("/v1/scenes/" + sc.id).status != 200) {
        ++scenes_lost;
        shared.Note("scene " + sc.id + " lost");
      }
    }
    for (const std::string& id : deleted)
      if (http.Get("/v1/scenes/" + id).status != 404) ++deleted_back;
  }

  // The database after a graceful stop, read-only.
  const int term_code = server_gone ? -1 : server.Stop(SIGTERM, 60);
  const std::string db = server.db_path();
  const std::string integrity = Joined(Sql(db, "PRAGMA integrity_check"));
  const auto fk_rows = Sql(db, "PRAGMA foreign_key_check");
  long corrupt_rows = 0;
  std::vector<std::pair<std::string, std::string>> row_results;
  for (const RowCheck& c : RowChecks()) {
    std::string err;
    const long n = Count(db, c.sql, &err);
    row_results.emplace_back(c.what, n < 0 ? "error: " + err : std::to_string(n));
    if (n != 0) ++corrupt_rows;  // a failed check counts as corrupt: it proves nothing
  }
  std::string err;
  const long db_jobs = Count(db, "SELECT count(*) FROM jobs", &err);
  const long db_graphs = Count(db, "SELECT count(*) FROM graphs", &err);
  const long db_live =
      Count(db, "SELECT count(*) FROM jobs WHERE state IN ('queued','running')", &err);
  const double wall_s = Seconds(t0, Clock::now());

  const bool fk_ok = fk_rows.empty();
  const bool pass = !server_gone && listed && lost == 0 && never_ending == 0 && graphs_bad == 0 &&
                    results_bad == 0 && scenes_lost == 0 && deleted_back == 0 &&
                    integrity == "ok" && fk_ok && corrupt_rows == 0 &&
                    integrity_failures_after_kill == 0 && restart_failures == 0 &&
                    shared.idempotency_violations == 0 && shared.accepted_404_during_run == 0 &&
                    cancel_queued_not_cancelled == 0 && db_live == 0;

  std::printf("# soak_bench: kill -9 under load, then a count\n\n");
  std::printf(
      "server: `dismantle serve --workers %d`; %d clients (seed %llu), a kill every %d-%d ms "
      "after the restart printed its port; machine: %u cores\n\n",
      opt.workers, opt.clients, static_cast<unsigned long long>(opt.seed), opt.min_interval_ms,
      opt.max_interval_ms, std::thread::hardware_concurrency());
  std::printf("| measure | value |\n|---|---:|\n");
  auto row = [](const std::string& what, const std::string& value) {
    std::printf("| %s | %s |\n", what.c_str(), value.c_str());
  };
  auto num = [](long v) {
    return std::to_string(v);
  };
  auto fixed = [](double v, int digits) {
    char text[64];
    std::snprintf(text, sizeof(text), "%.*f", digits, v);
    return std::string(text);
  };
  row("kills (kill -9)", num(kills));
  row("restarts",
      num(restarts) + (restart_failures ? " (" + num(restart_failures) + " failed)" : ""));
  row("restart, exec to /healthz 200: mean / max s",
      fixed(restarts ? restart_sum_s / restarts : 0, 2) + " / " + fixed(restart_max_s, 2));
  row("kills that interrupted running jobs (jobs interrupted)",
      num(kills_with_running) + " (" + num(running_at_kills) + ")");
  row("integrity_check after each kill: failures", num(integrity_failures_after_kill));
  row("requests sent", num(shared.requests));
  row("requests without an answer: server down (killed) / server up",
      num(shared.failed_down) + " / " + num(shared.failed_up));
  row("answers 5xx / 429 / other unexpected 4xx",
      num(shared.status_5xx) + " / " + num(shared.status_429) + " / " + num(shared.status_other));
  row("scenes stored / lost", num(static_cast<long>(scenes.size())) + " / " + num(scenes_lost));
  row("scenes deleted (204) / back after restarts",
      num(static_cast<long>(deleted.size())) + " / " + num(deleted_back));
  row("plans posted (held back: queue full)",
      num(shared.plans_posted) + " (" + num(shared.plans_held_back) + ")");
  row("with Idempotency-Key / replays / retries after a lost answer",
      num(shared.keyed_posts) + " / " + num(shared.replays) + " / " + num(shared.keyed_retries));
  row("idempotency violations (replay got another job or an error)",
      num(shared.idempotency_violations));
  row("accepted jobs (202)", num(static_cast<long>(accepted.size())));
  row("jobs found", num(static_cast<long>(accepted.size()) - lost));
  row("**jobs lost** (accepted, absent)", "**" + num(lost) + "**");
  row("accepted jobs answered 404 during the run", num(shared.accepted_404_during_run));
  row("**jobs never ending** (not final after the settle)", "**" + num(never_ending) + "**");
  for (const char* s : {"succeeded", "truncated", "cancelled"})
    row("state " + std::string(s), num(states[s]));
  row("state failed: worker lost (3 attempts, recovery)", num(worker_lost));
  row("state failed: other", num(failed_other));
  row("state queued / running (at the end)",
      num(states["queued"]) + " / " + num(states["running"]));
  std::string attempts_text;
  for (const auto& [n, count] : attempts)
    attempts_text += (attempts_text.empty() ? "" : ", ") + num(n) + ": " + num(count);
  row("attempts of accepted jobs (attempts: jobs)", attempts_text);
  row("jobs stored but never acknowledged (answer lost)", num(unacknowledged));
  row("cancels acknowledged / on live jobs / of those not ended cancelled",
      num(static_cast<long>(cancels.size())) + " / " + num(cancels_on_live) + " / " +
          num(cancel_running_not_cancelled));
  row("of those, ended otherwise over 1.5 s after the cancel (max ms after)",
      num(cancel_ignored) + " (" + std::to_string(cancel_ignored_max_ms) + ")");
  row("cancelled at once, later not cancelled", num(cancel_queued_not_cancelled));
  row("event streams opened / ended with done",
      num(shared.event_streams) + " / " + num(shared.event_streams_done));
  row("graphs read back (every node page) / bad", num(graphs_checked) + " / " + num(graphs_bad));
  row("goal results missing", num(results_bad));
  row("SIGTERM at the end: exit code", num(term_code));
  row("database rows: jobs / graphs / live jobs",
      num(db_jobs) + " / " + num(db_graphs) + " / " + num(db_live));
  row("**PRAGMA integrity_check**", "**" + integrity + "**");
  row("**PRAGMA foreign_key_check**", fk_ok ? "**ok**" : "**" + Joined(fk_rows) + "**");
  for (const auto& [what, value] : row_results)
    row("rows: " + what, value);
  row("**corrupt-row checks failing**", "**" + num(corrupt_rows) + "**");
  row("wall time: load with kills / settle / total s",
      fixed(load_s, 1) + " / " + fixed(settle_s, 1) + " / " + fixed(wall_s, 1));
  row("**result**", pass ? "**PASS**" : "**FAIL**");
  std::printf("\n");
  if (!first_integrity_failure.empty())
    std::printf("integrity: %s\n", first_integrity_failure.c_str());
  for (const std::string& id : lost_ids)
    std::printf("lost: %s\n", id.c_str());
  for (const std::string& id : never_ids)
    std::printf("never ending: %s\n", id.c_str());
  for (const std::string& n : shared.notes)
    std::printf("note: %s\n", n.c_str());
  std::fflush(stdout);

  if (!opt.keep_dir.empty()) {
    Keep(server, opt.keep_dir);
  } else if (!pass) {
    Keep(server, "soak-failure-" + std::to_string(opt.seed));
  }
  return pass ? 0 : 1;
}
