// Several machines (issue 16), measured on this one: one plan's stability checks spread over
// `dismantle worker` processes on a shared PostgreSQL, side by side in one run.
//
// Starts its own PostgreSQL (scripts/pg-test-server.sh, in a temporary folder) and, for each
// row, a new database with one `dismantle serve --workers 0` and the worker processes (one
// check thread each). The plan is experiment 1 without optimizations (Table I's first row:
// every configuration is simulated, 507 checks); on workers each level's checks go out at
// once even without D. Rows:
//   local, 1 thread     the same plan in one `dismantle serve` on SQLite with 1 check thread
//   1 worker            1 worker process, its checks as tasks in PostgreSQL
//   2 workers           2 worker processes
//   2 workers, again    the same plan once more on a new upload of the scene: every verdict
//                       is remembered
// and, for the machine itself, the same plan as `dismantle plan` (one process, no store) alone
// and twice at once: two independent processes on this machine's two cores are not twice as
// fast as one when its host shares them (the ceiling of any 2-worker speed-up here).
// It prints checks per second, the speed-up over 1 worker, the overhead per task: the
// check-thread time a task costs beyond the local run's, (T(1 worker) - T(local)) / checks,
// and the processor time of the plan: in the dismantle processes (server and workers) and in
// PostgreSQL (its server processes), from /proc, with what a task costs beyond a local check.
// It also prints how each check thread spent the plan (busy, waiting for a processor, waiting
// for a task; /proc/PID/task/TID/schedstat), and with --statements the statements PostgreSQL
// ran for each plan (claims, outcome writes, publications).
// Each row is the median of --repeat plans (3), the rows taken in turn; each setup of processes
// first runs a warm-up plan (unless --cold), as a deployment's processes are warm.
//   cluster_bench [--scene examples/experiment1.json] [--optimizations none] [--repeat 3]
//                 [--statements]   (counts each plan's statements, and lists those of the
//                                   median 2-worker plan: pg_stat_statements, which slows them)
//                 [--cold]         (no warm-up plan: new processes run the measured plan)
//                 [--sharing examples/tower.json]  (instead: two users' plans on 2 workers, a
//                                   small one posted 1 s into --scene's; see Sharing. With
//                                   --scene examples/six_stacks.json --repeat 1: the queue holds
//                                   about a thousand of the big plan's tasks by then)
//                 [--loop 100]     (instead: that many plans in a row on one database and 2
//                                   workers, each scene deleted after its plan; see Loop)
//                 [--rtt-ms 0.5]   (the workers' connections go through a proxy that adds this
//                                   to each round trip, half each way, as workers on other
//                                   machines; the API server stays beside the database. The
//                                   proxy runs here too: compare with --rtt-ms 0.01, its own
//                                   cost; the round trips measured are printed)
// Exit code 0 when every plan succeeded with the same graph; 1 otherwise; 2 for a failed setup.

#include <fcntl.h>
#include <spawn.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <libpq-fe.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include "tests/support/delay_proxy.h"
#include "tests/support/http_client.h"
#include "tests/support/server_process.h"
#include "tests/support/test_postgres.h"

namespace {

using dismantle::testing::HttpClient;
using dismantle::testing::HttpReply;
using dismantle::testing::ServerProcess;
using dismantle::testing::WorkerProcess;
using nlohmann::json;

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Processor seconds (user and system) that process `pid` has used, or 0 when it is gone; with
// `reaped`, also those of its children that ended and that it waited for.
double CpuSeconds(pid_t pid, bool reaped = false) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t paren = stat.rfind(')');  // the name may hold spaces
  if (paren == std::string::npos) return 0;
  std::istringstream fields(stat.substr(paren + 2));
  std::string f;
  double ticks = 0;
  const int last = reaped ? 17 : 15;
  for (int i = 3; i <= last && fields >> f; ++i)
    if (i >= 14) ticks += std::atof(f.c_str());  // utime, stime (, cutime, cstime)
  return ticks / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

// The processes whose parent is `parent`.
std::vector<pid_t> Children(pid_t parent) {
  std::vector<pid_t> out;
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream in(entry.path() / "stat");
    std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t paren = stat.rfind(')');
    if (paren == std::string::npos) continue;
    std::istringstream fields(stat.substr(paren + 2));
    std::string state;
    long ppid = 0;
    fields >> state >> ppid;
    if (ppid == parent) out.push_back(static_cast<pid_t>(std::atol(name.c_str())));
  }
  return out;
}

// What one thread did, from /proc/PID/task/TID/schedstat: seconds on a processor, and seconds
// runnable but waiting for one (in the run queue).
struct ThreadTime {
  double run = 0;
  double wait = 0;
};

// Each thread of process `pid`, by thread id.
std::map<pid_t, ThreadTime> ThreadTimes(pid_t pid) {
  std::map<pid_t, ThreadTime> out;
  std::error_code ec;
  for (const auto& entry :
       std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
    const pid_t tid = static_cast<pid_t>(std::atol(entry.path().filename().c_str()));
    std::ifstream in(entry.path() / "schedstat");
    double run_ns = 0, wait_ns = 0;
    if (in >> run_ns >> wait_ns) out[tid] = ThreadTime{run_ns / 1e9, wait_ns / 1e9};
  }
  return out;
}

// Processor time of a set of processes: the dismantle ones and PostgreSQL's (its postmaster
// and the server processes it forked; the connections are pooled, so they live through a plan).
struct Cpu {
  std::vector<pid_t> dismantle;
  pid_t postmaster = -1;
  double DismantleSeconds() const {
    double s = 0;
    for (pid_t p : dismantle)
      s += CpuSeconds(p);
    return s;
  }
  // The threads of the workers (every process but the first, the server), for CheckThreads.
  std::vector<std::map<pid_t, ThreadTime>> WorkerThreads() const {
    std::vector<std::map<pid_t, ThreadTime>> out;
    for (size_t i = 1; i < dismantle.size(); ++i)
      out.push_back(ThreadTimes(dismantle[i]));
    return out;
  }
  // What the busiest thread of each worker (its one check thread) did since `before`, summed
  // over the workers.
  ThreadTime CheckThreads(const std::vector<std::map<pid_t, ThreadTime>>& before) const {
    ThreadTime sum;
    for (size_t i = 1; i < dismantle.size() && i - 1 < before.size(); ++i) {
      ThreadTime most;
      for (const auto& [tid, t] : ThreadTimes(dismantle[i])) {
        auto it = before[i - 1].find(tid);
        const ThreadTime was = it == before[i - 1].end() ? ThreadTime{} : it->second;
        if (t.run - was.run > most.run) most = ThreadTime{t.run - was.run, t.wait - was.wait};
      }
      sum.run += most.run;
      sum.wait += most.wait;
    }
    return sum;
  }
  // Each PostgreSQL process's seconds, by pid, with its title ("postgres: walwriter", ...).
  std::map<pid_t, std::pair<std::string, double>> PostgresProcesses() const {
    std::map<pid_t, std::pair<std::string, double>> out;
    if (postmaster <= 0) return out;
    for (pid_t p : Children(postmaster)) {
      std::string title = ReadFile("/proc/" + std::to_string(p) + "/cmdline");
      title = title.substr(0, title.find('\0'));
      std::ifstream in("/proc/" + std::to_string(p) + "/schedstat");
      double ns = 0;
      in >> ns;
      out[p] = {title.substr(0, 60), ns / 1e9};
    }
    return out;
  }
  double PostgresSeconds() const {
    if (postmaster <= 0) return 0;
    // The postmaster's ended children (a backend of a closed connection, an autovacuum worker)
    // count too.
    double s = CpuSeconds(postmaster, true);
    for (pid_t p : Children(postmaster))
      s += CpuSeconds(p);
    return s;
  }
};

struct Run {
  std::string name;
  bool ok = false;
  double cpu_dismantle = 0;  // processor seconds during the plan
  double cpu_postgres = 0;
  double seconds = 0;      // the plan's wall_seconds
  double check_share = 0;  // the workers' check threads' processor time / (workers x wall)
  double wait_share = 0;   // their time runnable but without a processor / (workers x wall)
  int64_t attempts = 0;
  int64_t remembered = 0;
  int64_t stable = 0;
  std::string sequences;
  std::string statements;  // PostgreSQL's statements during the plan, by kind (pg_stat_statements)
  std::string statement_list;  // every statement kind (--statements)
  std::string scene_id;
  std::string cpu_by_process;     // PostgreSQL's processor time by process during the plan
  std::string dismantle_threads;  // each dismantle process's check thread and other threads
  std::string connections;        // the connections' last statements (--statements)
};

// `select` over what PostgreSQL ran on the database at `url` since its last
// pg_stat_statements_reset() (but these reads).
std::string FromStatements(const std::string& url, const std::string& select) {
  auto read = dismantle::testing::PostgresQuery(
      url, "SELECT " + select +
               " FROM pg_stat_statements WHERE dbid = (SELECT oid FROM pg_database WHERE datname "
               "= current_database()) AND query NOT LIKE '%pg_stat_statements%'");
  return read ? *read : "unknown (" + read.error().ToString() + ")";
}

// All statements, and the task claims, outcome writes and task publications among them.
std::string StatementsOf(const std::string& url) {
  return FromStatements(url,
                        "format('%s (claims %s, outcome writes %s, publications %s)', sum(calls), "
                        "sum(calls) FILTER (WHERE query LIKE 'WITH expired AS%'), "
                        "sum(calls) FILTER (WHERE query LIKE 'WITH o AS%'), "
                        "sum(calls) FILTER (WHERE query LIKE 'WITH runs AS%'))");
}

// Every statement kind, most called first: calls, plans made, mean and total time in
// PostgreSQL, and the statement's start.
std::string StatementListOf(const std::string& url) {
  return FromStatements(
      url,
      "string_agg(format('| %s | %s | %s | %s | %s | %s |', calls, plans, "
      "round(total_plan_time::numeric, 1), "
      "round(mean_exec_time::numeric, 3), round(total_exec_time::numeric, 1), "
      "replace(left(regexp_replace(query, '[[:space:]]+', ' ', 'g'), 90), '|', '/')), E'\n' "
      "ORDER BY calls DESC)");
}

// Posts the scene and the plan to `port`, waits for the end and reads its summary and the
// processor time `cpu` used meanwhile.
Run Plan(const std::string& name, int port, const std::string& scene, const std::string& request,
         const Cpu& cpu) {
  Run run;
  run.name = name;
  HttpClient http(port, 600);
  const double dismantle_before = cpu.DismantleSeconds();
  const double postgres_before = cpu.PostgresSeconds();
  const auto threads_before = cpu.WorkerThreads();
  std::vector<std::map<pid_t, ThreadTime>> all_before;
  for (pid_t p : cpu.dismantle)
    all_before.push_back(ThreadTimes(p));
  const auto processes_before = cpu.PostgresProcesses();
  HttpReply created = http.Post("/v1/scenes", scene);
  const std::string scene_id = json::parse(created.body, nullptr, false).value("id", "");
  run.scene_id = scene_id;
  HttpReply accepted = http.Post("/v1/scenes/" + scene_id + "/plans", request);
  const std::string job_id = json::parse(accepted.body, nullptr, false).value("id", "");
  if (job_id.empty()) {
    std::fprintf(stderr, "%s: plan not accepted: %d %s\n", name.c_str(), accepted.status,
                 accepted.body.c_str());
    return run;
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::hours(1);
  json job;
  while (std::chrono::steady_clock::now() < deadline) {
    job = json::parse(http.Get("/v1/jobs/" + job_id).body, nullptr, false);
    const std::string state = job.value("state", "");
    if (state != "queued" && state != "running") break;
    // The plan's own clock gives its time: a slow poll costs it nothing, a fast one would take
    // processor time from it (a request and a statement each time).
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
  }
  run.cpu_dismantle = cpu.DismantleSeconds() - dismantle_before;
  run.cpu_postgres = cpu.PostgresSeconds() - postgres_before;
  const ThreadTime check = cpu.CheckThreads(threads_before);
  for (const auto& [pid, now] : cpu.PostgresProcesses()) {
    auto it = processes_before.find(pid);
    const double used = now.second - (it == processes_before.end() ? 0 : it->second.second);
    if (used > 0) {
      char line[128];
      std::snprintf(line, sizeof line, "| %.3f | %d | %s |\n", used, static_cast<int>(pid),
                    now.first.c_str());
      run.cpu_by_process += line;
    }
  }
  for (size_t i = 0; i < cpu.dismantle.size(); ++i) {
    // The busiest thread of a worker is its check thread; the server has none.
    double most = 0, rest = 0;
    int busy = 0;
    for (const auto& [tid, t] : ThreadTimes(cpu.dismantle[i])) {
      auto it = all_before[i].find(tid);
      const double used = t.run - (it == all_before[i].end() ? 0 : it->second.run);
      if (used > 0.001) ++busy;
      if (i > 0 && used > most) {
        rest += most;
        most = used;
      } else {
        rest += used;
      }
    }
    char line[160];
    std::snprintf(line, sizeof line, "| %s | %.3f | %.3f | %d |\n",
                  i == 0 ? "server" : ("worker " + std::to_string(i)).c_str(), most, rest, busy);
    run.dismantle_threads += line;
  }
  if (job.value("state", "") != "succeeded") {
    std::fprintf(stderr, "%s: %s\n", name.c_str(), job.dump().c_str());
    return run;
  }
  const json& s = job["summary"];
  run.ok = true;
  run.seconds = s.value("wall_seconds", 0.0);
  // Check threads work only in the plan: their time over the plan's wall time.
  if (cpu.dismantle.size() > 1 && run.seconds > 0) {
    const double capacity = static_cast<double>(cpu.dismantle.size() - 1) * run.seconds;
    run.check_share = check.run / capacity;
    run.wait_share = check.wait / capacity;
  }
  run.attempts = s.value("attempts", int64_t{0});
  run.remembered = s.value("remembered", int64_t{0});
  run.stable = s.value("stable_configurations", int64_t{0});
  run.sequences = s.value("sequences", "");
  return run;
}

// One plan of `scene` on `port` whose scene is deleted afterwards, and its remembered verdicts
// with it: the processes, their connections and PostgreSQL's server processes are warm for the
// measured plan, as in a deployment, which runs one plan after another.
bool WarmUp(int port, const std::string& scene, const std::string& request, const Cpu& cpu) {
  const Run run = Plan("warm-up", port, scene, request, cpu);
  if (!run.ok) return false;
  HttpClient http(port, 60);
  return http.Request("DELETE", "/v1/scenes/" + run.scene_id).status == 204;
}

// Runs `count` `dismantle plan` processes of `scene_path` at once, one check thread each;
// returns the wall seconds until the last ended, or -1 when one failed.
double PlanProcesses(int count, const std::string& scene_path, const std::string& optimizations) {
  const auto start = std::chrono::steady_clock::now();
  std::vector<pid_t> pids;
  posix_spawn_file_actions_t quiet;
  posix_spawn_file_actions_init(&quiet);
  posix_spawn_file_actions_addopen(&quiet, 1, "/dev/null", O_WRONLY, 0);
  for (int i = 0; i < count; ++i) {
    std::vector<std::string> args = {DISMANTLE_BINARY, "plan",      scene_path, "--opt",
                                     optimizations,    "--threads", "1"};
    std::vector<char*> argv;
    for (std::string& a : args)
      argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = -1;
    if (posix_spawn(&pid, DISMANTLE_BINARY, &quiet, nullptr, argv.data(), environ) == 0)
      pids.push_back(pid);
  }
  posix_spawn_file_actions_destroy(&quiet);
  bool ok = static_cast<int>(pids.size()) == count;
  for (pid_t pid : pids) {
    int status = 0;
    ok = ::waitpid(pid, &status, 0) == pid && WIFEXITED(status) && WEXITSTATUS(status) == 0 && ok;
  }
  if (!ok) return -1;
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Uploads `scene` and asks for its plan; the job's id, or "" when refused. With `scene_id`, the
// upload's id.
std::string PostPlan(HttpClient& http, const std::string& scene, const std::string& request,
                     std::string* scene_id = nullptr) {
  HttpReply created = http.Post("/v1/scenes", scene);
  const std::string id = json::parse(created.body, nullptr, false).value("id", "");
  if (scene_id != nullptr) *scene_id = id;
  HttpReply accepted = http.Post("/v1/scenes/" + id + "/plans", request);
  return json::parse(accepted.body, nullptr, false).value("id", "");
}

// Seconds from `posted` until job `job_id` succeeded (polled every 10 ms), or -1 when it
// failed or took longer than `limit`.
double SecondsUntilDone(HttpClient& http, const std::string& job_id,
                        std::chrono::steady_clock::time_point posted,
                        std::chrono::seconds limit = std::chrono::minutes(30)) {
  const auto deadline = posted + limit;
  while (!job_id.empty() && std::chrono::steady_clock::now() < deadline) {
    const json job = json::parse(http.Get("/v1/jobs/" + job_id).body, nullptr, false);
    const std::string state = job.value("state", "");
    if (state == "succeeded")
      return std::chrono::duration<double>(std::chrono::steady_clock::now() - posted).count();
    if (state != "queued" && state != "running") return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return -1;
}

// Drops a run's database once its processes have stopped (declared before them, it is destroyed
// after them). PostgreSQL's autovacuum visits every database in turn, one worker each
// autovacuum_naptime / databases: the databases of earlier runs, left, added their workers to
// the measured plans' PostgreSQL time (a deployment has one database).
struct DroppedAtEnd {
  std::string url;
  ~DroppedAtEnd() { (void)dismantle::testing::DropTestDatabase(url); }
};

// A new database with one `dismantle serve --workers 0` and two workers of one check thread
// each; its processes stop, then its database is dropped, when it goes.
struct TwoWorkers {
  DroppedAtEnd dropped;
  ServerProcess server;
  std::vector<std::unique_ptr<WorkerProcess>> workers;
};

// Starts a TwoWorkers; nullptr when a part did not start.
std::unique_ptr<TwoWorkers> StartTwoWorkers() {
  auto url = dismantle::testing::CreateTestDatabase();
  if (!url) return nullptr;
  auto cluster = std::make_unique<TwoWorkers>();
  cluster->dropped.url = *url;
  cluster->server.UseDatabase(*url);
  if (!cluster->server.Start({"--workers", "0"})) return nullptr;
  for (int i = 0; i < 2; ++i) {
    cluster->workers.push_back(std::make_unique<WorkerProcess>());
    if (!cluster->workers.back()->Start(*url, {"--threads", "1"})) return nullptr;
  }
  return cluster;
}

// Two users on one cluster (--sharing): a small plan's time alone and when it is posted 1 s
// after a big plan, on 2 worker processes, with the queue shared by turns (migration 5) and
// first come first served as before it (a trigger sets every task's turn to 0). Each row on its
// own new database and processes, the rows taken in turn, the medians printed. Every measured
// plan checks its configurations: the scenes of the plans before are deleted, and their
// remembered verdicts with them.
int Sharing(const std::string& big, const std::string& small, const std::string& request,
            int repeat) {
  struct Times {
    std::vector<double> alone, during, big;
  };
  std::map<bool, Times> rows;  // by first come first served
  for (int r = 0; r < repeat; ++r) {
    for (bool fifo : {true, false}) {
      const std::unique_ptr<TwoWorkers> cluster = StartTwoWorkers();
      if (!cluster) return 2;
      if (fifo) {
        auto trigger = dismantle::testing::PostgresQuery(
            cluster->dropped.url,
            "CREATE FUNCTION no_turns() RETURNS trigger LANGUAGE plpgsql AS "
            "$$ BEGIN NEW.turn := 0; RETURN NEW; END $$; "
            "CREATE TRIGGER no_turns BEFORE INSERT ON tasks FOR EACH ROW "
            "EXECUTE FUNCTION no_turns()");
        if (!trigger) {
          std::fprintf(stderr, "%s\n", trigger.error().ToString().c_str());
          return 2;
        }
      }
      HttpClient http(cluster->server.port(), 600);
      Times& t = rows[fifo];
      // Warm processes, as in a deployment; the warm-up's scene is deleted, and its verdicts
      // with it, so that the measured plans check every configuration.
      auto posted = std::chrono::steady_clock::now();
      std::string warm_scene;
      if (SecondsUntilDone(http, PostPlan(http, small, request, &warm_scene), posted) < 0 ||
          http.Request("DELETE", "/v1/scenes/" + warm_scene).status != 204) {
        return 1;
      }
      posted = std::chrono::steady_clock::now();
      std::string alone_scene;
      t.alone.push_back(
          SecondsUntilDone(http, PostPlan(http, small, request, &alone_scene), posted));
      if (http.Request("DELETE", "/v1/scenes/" + alone_scene).status != 204) return 1;
      const auto big_posted = std::chrono::steady_clock::now();
      const std::string big_job = PostPlan(http, big, request);
      std::this_thread::sleep_for(std::chrono::seconds(1));
      posted = std::chrono::steady_clock::now();
      t.during.push_back(SecondsUntilDone(http, PostPlan(http, small, request), posted));
      // A big plan that would take long (a scene of many bodies) is cancelled after 20 s: the
      // small plan's time is what this measures.
      t.big.push_back(SecondsUntilDone(http, big_job, big_posted, std::chrono::seconds(20)));
      if (t.big.back() < 0) (void)http.Post("/v1/jobs/" + big_job + ":cancel", "");
    }
  }
  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() || v.front() < 0 ? -1.0 : v[v.size() / 2];
  };
  const auto seconds = [](double s) {
    char text[32];
    std::snprintf(text, sizeof text, s < 0 ? "over 20 (cancelled)" : "%.2f", s);
    return std::string(text);
  };
  std::printf(
      "| queue | small plan alone s | small plan during the big one s | big plan s |\n"
      "|---|---:|---:|---:|\n");
  bool ok = true;
  for (bool fifo : {true, false}) {
    const Times& t = rows[fifo];
    const double a = median(t.alone), d = median(t.during), b = median(t.big);
    ok = ok && a > 0 && d > 0;
    std::printf("| %s | %.2f | %.2f | %s |\n", fifo ? "first come first served" : "by turns", a, d,
                seconds(b).c_str());
  }
  std::printf("(%d rounds; times from the plan's POST until the client saw it succeeded)\n",
              repeat);
  return ok ? 0 : 1;
}

// Plans one after the other on one database (--loop N), as a long-lived deployment sees them:
// a server with --workers 0 and two workers, the plan posted N times (after one to warm the
// processes), its scene deleted after each, and its verdicts with it, so that every plan checks
// its configurations. Prints the plans' times (from the POST until the client saw it
// succeeded), the medians of the first and the last tenth (a statement whose cost grows with
// the dead rows of ended plans shows as a rise), the plans slower than 1.5 times the median,
// and the deadlocks and lock waits over 1 s in PostgreSQL's log (`log_lock_waits`).
int Loop(const std::string& scene, const std::string& request, int count,
         const std::string& postgres_log, bool lock_waits_logged) {
  const std::unique_ptr<TwoWorkers> cluster = StartTwoWorkers();
  if (!cluster) return 2;
  HttpClient http(cluster->server.port(), 600);
  std::vector<double> times;
  for (int i = 0; i <= count; ++i) {
    std::string scene_id;
    const auto posted = std::chrono::steady_clock::now();
    const double seconds =
        SecondsUntilDone(http, PostPlan(http, scene, request, &scene_id), posted);
    if (seconds < 0 || http.Request("DELETE", "/v1/scenes/" + scene_id).status != 204) {
      std::fprintf(stderr, "plan %d failed or its scene could not be deleted\n", i);
      return 1;
    }
    if (i > 0) times.push_back(seconds);
  }
  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  std::vector<double> sorted = times;
  std::sort(sorted.begin(), sorted.end());
  const size_t tenth = std::max<size_t>(1, times.size() / 10);
  const double middle = median(times);
  const auto slow = std::count_if(times.begin(), times.end(), [&](double t) {
    return t > 1.5 * middle;
  });
  const std::string log = ReadFile(postgres_log);
  const auto occurrences = [&](const std::string& what) {
    int n = 0;
    for (size_t at = log.find(what); at != std::string::npos; at = log.find(what, at + 1))
      ++n;
    return n;
  };
  std::printf(
      "| plans | median s | 90th percentile s | slowest s | first tenth s | last tenth s | "
      "over 1.5x the median | deadlocks | lock waits over 1 s |\n"
      "|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  // Other DISMANTLE_PG_OPTIONS than log_lock_waits: its count is not known, not 0.
  const std::string waits =
      lock_waits_logged ? std::to_string(occurrences("still waiting for")) : "not logged";
  std::printf("| %zu | %.2f | %.2f | %.2f | %.2f | %.2f | %ld | %d | %s |\n", times.size(), middle,
              sorted[sorted.size() * 9 / 10], sorted.back(),
              median(std::vector<double>(times.begin(), times.begin() + static_cast<long>(tenth))),
              median(std::vector<double>(times.end() - static_cast<long>(tenth), times.end())),
              static_cast<long>(slow), occurrences("deadlock detected"), waits.c_str());
  return 0;
}

}  // namespace

// The median time of `SELECT 1` on one connection to `url`, in milliseconds (-1 if it fails).
double MedianRoundTripMs(const std::string& url) {
  PGconn* conn = PQconnectdb(url.c_str());
  std::vector<double> ms;
  if (PQstatus(conn) == CONNECTION_OK) {
    for (int i = 0; i < 51; ++i) {
      const auto start = std::chrono::steady_clock::now();
      PGresult* r = PQexec(conn, "SELECT 1");
      const bool ok = PQresultStatus(r) == PGRES_TUPLES_OK;
      PQclear(r);
      if (!ok) break;
      ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
              .count());
    }
  }
  PQfinish(conn);
  if (ms.size() < 51) return -1;
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

int main(int argc, char** argv) {
  std::string scene_path = std::string(DISMANTLE_SOURCE_DIR) + "/examples/experiment1.json";
  std::string optimizations = "none";
  int repeat = 3;
  bool list_statements = false;
  bool cold = false;
  std::string sharing;  // the small plan's scene
  int loop = 0;         // plans in a row on one database
  double rtt_ms = 0;    // added to each round trip of the workers' connections
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--scene") == 0 && i + 1 < argc) {
      scene_path = argv[++i];
    } else if (std::strcmp(argv[i], "--optimizations") == 0 && i + 1 < argc) {
      optimizations = argv[++i];
    } else if (std::strcmp(argv[i], "--repeat") == 0 && i + 1 < argc) {
      repeat = std::max(1, std::atoi(argv[++i]));
    } else if (std::strcmp(argv[i], "--statements") == 0) {
      list_statements = true;
    } else if (std::strcmp(argv[i], "--cold") == 0) {
      cold = true;
    } else if (std::strcmp(argv[i], "--sharing") == 0 && i + 1 < argc) {
      sharing = argv[++i];
    } else if (std::strcmp(argv[i], "--loop") == 0 && i + 1 < argc) {
      loop = std::max(1, std::atoi(argv[++i]));
    } else if (std::strcmp(argv[i], "--rtt-ms") == 0 && i + 1 < argc) {
      rtt_ms = std::max(0.0, std::atof(argv[++i]));
    } else {
      std::fprintf(stderr,
                   "usage: cluster_bench [--scene FILE] [--optimizations LETTERS] [--repeat N] "
                   "[--statements] [--cold] [--sharing SMALL_SCENE] [--loop PLANS] "
                   "[--rtt-ms MS]\n");
      return 2;
    }
  }
  const std::string scene = ReadFile(scene_path);
  if (scene.empty()) {
    std::fprintf(stderr, "cannot read %s\n", scene_path.c_str());
    return 2;
  }
  const std::string request =
      R"({"optimizations": ")" + optimizations + R"(", "threads": 1, "time_limit_s": 3600})";

  // A PostgreSQL of our own, stopped at the end.
  char dir_template[] = "/tmp/dismantle_cluster_bench_XXXXXX";
  const char* state = ::mkdtemp(dir_template);
  if (state == nullptr) return 2;
  const std::string script = std::string(DISMANTLE_SOURCE_DIR) + "/scripts/pg-test-server.sh";
  // With --statements, pg_stat_statements counts the statements of each plan (unless other
  // options are given). Only then: in one side-by-side run it raised PostgreSQL's processor
  // time per 2-worker plan from 0.12 s to 0.14 s.
  if (list_statements)
    ::setenv("DISMANTLE_PG_OPTIONS",
             "-c shared_preload_libraries=pg_stat_statements "
             "-c pg_stat_statements.track_planning=on",
             0);
  if (loop > 0) ::setenv("DISMANTLE_PG_OPTIONS", "-c log_lock_waits=on", 0);
  if (std::system((script + " start " + state + " >/dev/null").c_str()) != 0) {
    std::fprintf(stderr, "cannot start PostgreSQL (%s)\n", script.c_str());
    return 2;
  }
  ::setenv("DISMANTLE_TEST_PG_DIR", state, 1);
  struct StopPostgres {
    std::string command;
    ~StopPostgres() { (void)std::system(command.c_str()); }
  } stop{script + " stop " + state + " >/dev/null; rm -rf " + state};
  if (!sharing.empty()) {
    const std::string small = ReadFile(sharing);
    if (small.empty()) {
      std::fprintf(stderr, "cannot read %s\n", sharing.c_str());
      return 2;
    }
    return Sharing(scene, small, request, repeat);
  }
  std::string data = ReadFile(std::string(state) + "/datadir");
  while (!data.empty() && (data.back() == '\n' || data.back() == ' '))
    data.pop_back();
  if (loop > 0) {
    const char* options = std::getenv("DISMANTLE_PG_OPTIONS");
    return Loop(scene, request, loop, data + "/log",
                options != nullptr && std::strstr(options, "log_lock_waits=on") != nullptr);
  }
  const pid_t postmaster =
      static_cast<pid_t>(std::atol(ReadFile(data + "/pgdata/postmaster.pid").c_str()));
  // --rtt-ms: the workers reach PostgreSQL through a proxy that delays each direction by half
  // of it, as workers on other machines would (the API server stays beside the database).
  // The URLs are postgresql://USER@127.0.0.1:PORT/DATABASE.
  std::string base_url = ReadFile(std::string(state) + "/url");
  while (!base_url.empty() && (base_url.back() == '\n' || base_url.back() == ' '))
    base_url.pop_back();
  const auto port_part = [](const std::string& url) {
    const size_t colon = url.rfind(':');
    return std::make_pair(colon + 1, url.rfind('/') - colon - 1);  // position, length
  };
  std::unique_ptr<dismantle::testing::DelayProxy> proxy;
  if (rtt_ms > 0) {
    const auto [at, length] = port_part(base_url);
    const int pg_port = std::atoi(base_url.substr(at, length).c_str());
    proxy = std::make_unique<dismantle::testing::DelayProxy>(pg_port,
                                                             static_cast<int64_t>(rtt_ms * 500.0));
    if (pg_port <= 0 || !proxy->Start()) {
      std::fprintf(stderr, "cannot start the delay proxy\n");
      return 2;
    }
  }
  // A worker's URL: through the proxy, if any.
  const auto worker_url = [&](std::string url) {
    if (!proxy) return url;
    const auto [at, length] = port_part(url);
    return url.replace(at, length, std::to_string(proxy->port()));
  };

  // Each row is the median of `repeat` plans, each on a new database (a plan again on the same
  // one would find its verdicts remembered); the rows alternate so that a slow phase of this
  // shared machine falls on all of them.
  std::vector<std::vector<Run>> samples(4);
  auto local_plan = [&]() {
    ServerProcess local;
    if (!local.Start({"--workers", "1"})) return Run{};
    if (!cold && !WarmUp(local.port(), scene, request, Cpu{{local.pid()}})) return Run{};
    return Plan("local, 1 thread (SQLite)", local.port(), scene, request, Cpu{{local.pid()}});
  };
  auto on_workers = [&](int workers, bool again) {
    auto url = dismantle::testing::CreateTestDatabase();
    if (!url) {
      std::fprintf(stderr, "%s\n", url.error().ToString().c_str());
      return;
    }
    DroppedAtEnd dropped{*url};
    if (list_statements)
      (void)dismantle::testing::PostgresQuery(*url, "CREATE EXTENSION pg_stat_statements");
    ServerProcess server;
    server.UseDatabase(*url);
    if (!server.Start({"--workers", "0"})) {
      std::fprintf(stderr, "%s\n", server.log().c_str());
      return;
    }
    std::vector<std::unique_ptr<WorkerProcess>> procs;
    for (int i = 0; i < workers; ++i) {
      procs.push_back(std::make_unique<WorkerProcess>());
      if (!procs.back()->Start(worker_url(*url), {"--threads", "1"})) {
        std::fprintf(stderr, "worker did not start: %s\n", procs.back()->log().c_str());
        return;
      }
    }
    Cpu cpu{{server.pid()}, postmaster};
    for (const auto& w : procs)
      cpu.dismantle.push_back(w->pid());
    const std::string name = std::to_string(workers) + (workers == 1 ? " worker" : " workers");
    if (!cold && !WarmUp(server.port(), scene, request, cpu)) {
      std::fprintf(stderr, "%s: the warm-up plan failed\n", name.c_str());
      return;
    }
    const auto counted_plan = [&](const std::string& row) {
      if (list_statements)
        (void)dismantle::testing::PostgresQuery(*url, "SELECT pg_stat_statements_reset()");
      Run run = Plan(row, server.port(), scene, request, cpu);
      if (list_statements) {
        run.statements = StatementsOf(*url);
        run.statement_list = StatementListOf(*url);
        auto activity = dismantle::testing::PostgresQuery(
            *url,
            "SELECT string_agg(format('| %s | %s |', pid, left(query, 60)), E'\\n') FROM "
            "pg_stat_activity WHERE datname = current_database()");
        if (activity) run.connections = "| pid | last statement |\n|---:|---|\n" + *activity;
      }
      return run;
    };
    samples[workers].push_back(counted_plan(name));
    if (again) samples[3].push_back(counted_plan(name + ", again"));
  };
  if (proxy) {
    std::printf(
        "round trip of a statement: %.3f ms for the workers (through the proxy), %.3f ms "
        "for the server\n\n",
        MedianRoundTripMs(worker_url(base_url)), MedianRoundTripMs(base_url));
  }
  std::vector<double> alone, pair;  // `dismantle plan` once, and twice at once
  for (int r = 0; r < repeat; ++r) {
    samples[0].push_back(local_plan());
    on_workers(1, false);
    on_workers(2, true);
    alone.push_back(PlanProcesses(1, scene_path, optimizations));
    pair.push_back(PlanProcesses(2, scene_path, optimizations));
  }
  // Each round's own ratio (its 1-worker and 2-worker plans ran one after the other, so a slow
  // phase of the host falls on both), and the best of each row against each other.
  std::vector<double> round_ratios, round_ceilings;
  double best1 = 1e300, best2 = 1e300;
  for (size_t r = 0; r < samples[1].size() && r < samples[2].size(); ++r) {
    if (samples[1][r].seconds > 0 && samples[2][r].seconds > 0)
      round_ratios.push_back(samples[1][r].seconds / samples[2][r].seconds);
    if (r < alone.size() && r < pair.size() && alone[r] > 0 && pair[r] > 0)
      round_ceilings.push_back(2 * alone[r] / pair[r]);
    if (samples[1][r].seconds > 0) best1 = std::min(best1, samples[1][r].seconds);
    if (samples[2][r].seconds > 0) best2 = std::min(best2, samples[2][r].seconds);
  }
  std::vector<Run> runs;
  for (std::vector<Run>& row : samples) {
    if (row.empty()) continue;
    std::sort(row.begin(), row.end(), [](const Run& x, const Run& y) {
      return x.seconds < y.seconds;
    });
    Run median = row[row.size() / 2];
    for (const Run& r : row)
      median.ok = median.ok && r.ok && r.stable == row[0].stable;
    runs.push_back(median);
  }

  bool ok = runs.size() == 4;
  for (const Run& r : runs) {
    ok = ok && r.ok && r.stable == runs[0].stable && r.sequences == runs[0].sequences;
  }
  std::printf(
      "| run | checks | remembered | wall s | checks/s | vs 1 worker | CPU s dismantle | CPU s "
      "PostgreSQL |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|\n");
  const double one = runs.size() > 1 && runs[1].seconds > 0 ? runs[1].seconds : 0;
  for (const Run& r : runs) {
    const double rate = r.seconds > 0 ? static_cast<double>(r.attempts) / r.seconds : 0;
    std::printf("| %s | %lld | %lld | %.2f | %.1f | %.2fx | %.2f | %.2f |\n", r.name.c_str(),
                static_cast<long long>(r.attempts), static_cast<long long>(r.remembered), r.seconds,
                rate, one > 0 && r.seconds > 0 ? one / r.seconds : 0.0, r.cpu_dismantle,
                r.cpu_postgres);
  }
  if (runs.size() == 4 && runs[0].attempts > 0) {
    const double overhead_ms =
        (runs[1].seconds - runs[0].seconds) * 1000.0 / static_cast<double>(runs[0].attempts);
    std::printf("\noverhead per task: %.2f ms of check-thread time (1 worker against local)\n",
                overhead_ms);
    for (size_t i = 1; i <= 2; ++i) {
      const double extra = (runs[i].cpu_dismantle + runs[i].cpu_postgres - runs[0].cpu_dismantle) *
                           1000.0 / static_cast<double>(runs[0].attempts);
      std::printf(
          "processor time per task beyond a local check, %s: %.2f ms (%.2f in dismantle, "
          "%.2f in PostgreSQL)\n",
          runs[i].name.c_str(), extra,
          (runs[i].cpu_dismantle - runs[0].cpu_dismantle) * 1000.0 /
              static_cast<double>(runs[0].attempts),
          runs[i].cpu_postgres * 1000.0 / static_cast<double>(runs[0].attempts));
    }
    for (size_t i = 1; i < 3 && list_statements; ++i)
      std::printf("statements per plan, %s: %s\n", runs[i].name.c_str(),
                  runs[i].statements.c_str());
    if (list_statements) {
      std::printf(
          "\nstatements of the median 2-worker plan:\n| calls | plans | planning ms | mean ms | "
          "total ms | statement |\n|---:|---:|---:|---:|---:|---|\n%s\n\n",
          runs[2].statement_list.c_str());
      std::printf(
          "PostgreSQL's processes in that plan:\n| CPU s | pid | process |\n|---:|---:|---|"
          "\n%s\n",
          runs[2].cpu_by_process.c_str());
      std::printf(
          "dismantle's processes in that plan (CPU s):\n| process | check thread | other "
          "threads | threads that ran |\n|---|---:|---:|---:|\n%s\n",
          runs[2].dismantle_threads.c_str());
      std::printf("%s\n\n", runs[2].connections.c_str());
    }
    std::printf("2 workers against 1: %.2fx; remembered against first: %.1fx faster\n",
                runs[1].seconds / runs[2].seconds, runs[2].seconds / runs[3].seconds);
  }
  // The machine's own ceiling, side by side: two processes each doing the whole plan, against
  // one (the same work per process, so 2 x T(alone) / T(pair) is their speed-up).
  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? -1.0 : v[v.size() / 2];
  };
  const auto range = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    std::string out;
    for (double x : v)
      out += (out.empty() ? "" : " ") + std::to_string(x).substr(0, 4);
    return out;
  };
  if (!round_ratios.empty()) {
    std::printf(
        "2 workers against 1, round by round: median %.2fx (%s); best plan against best plan: "
        "%.2fx\n",
        median(round_ratios), range(round_ratios).c_str(), best1 / best2);
  }
  if (!round_ceilings.empty()) {
    std::printf("two processes against one, round by round: median %.2fx (%s)\n",
                median(round_ceilings), range(round_ceilings).c_str());
  }
  const double t1 = median(alone), t2 = median(pair);
  ok = ok && *std::min_element(alone.begin(), alone.end()) > 0 &&
       *std::min_element(pair.begin(), pair.end()) > 0;
  if (t1 > 0 && t2 > 0 && runs.size() == 4) {
    const double ceiling = 2 * t1 / t2;
    std::printf(
        "this machine: `dismantle plan` alone %.2f s, two at once %.2f s: two processes do "
        "%.2fx the work of one (the ceiling here); 2 workers reach %.0f %% of it\n",
        t1, t2, ceiling, 100.0 * (runs[1].seconds / runs[2].seconds) / ceiling);
  }
  if (runs.size() == 4) {
    std::printf(
        "check threads (time over the plan's wall time, per worker): 1 worker busy %.0f %%, "
        "waiting for a processor %.0f %%; 2 workers busy %.0f %%, waiting for a processor "
        "%.0f %% (the rest: waiting for a task)\n",
        100 * runs[1].check_share, 100 * runs[1].wait_share, 100 * runs[2].check_share,
        100 * runs[2].wait_share);
  }
  std::printf("graphs agree: %s\n", ok ? "yes" : "NO");
  return ok ? 0 : 1;
}
