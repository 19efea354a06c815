#include "server/worker.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <thread>

#include <spdlog/spdlog.h>

#include "api/geometry_cache.h"
#include "api/metrics.h"
#include "db/store.h"
#include "server/job_runner.h"
#include "server/process_setup.h"
#include "server/task_worker.h"

namespace dismantle {
namespace {

// Opens the store, trying again with backoff (0.5 s to 5 s) while the database is unreachable
// and no signal came: a worker started before its database waits for it.
Result<std::unique_ptr<db::Store>> OpenWithBackoff(const std::string& location,
                                                   const db::StoreOptions& options,
                                                   const sigset_t& signals) {
  int backoff_ms = 500;
  for (;;) {
    auto store = db::Store::Open(location, options);
    if (store || store.error().code != ErrorCode::kUnavailable) return store;
    spdlog::warn("{}; trying again in {} ms", store.error().message, backoff_ms);
    timespec wait{backoff_ms / 1000, (backoff_ms % 1000) * 1000000L};
    if (sigtimedwait(&signals, nullptr, &wait) > 0) return store;
    backoff_ms = std::min(backoff_ms * 2, 5000);
  }
}

}  // namespace

std::string ProcessWorkerId() {
  char host[256] = {};
  if (gethostname(host, sizeof(host) - 1) != 0 || host[0] == '\0') std::snprintf(host, 8, "host");
  return std::string(host) + "-" + std::to_string(getpid()) + "-" + db::NewId().substr(0, 4);
}

int RunWorker(const WorkerConfig& config) {
  // Signals are taken by one thread with sigwait; every other thread inherits the mask.
  sigset_t signals = StartProcess(config.log_level);

  db::StoreOptions store_options;
  store_options.lease_ms = static_cast<int64_t>(config.lease_s * 1000);
  store_options.worker_id = ProcessWorkerId();
  store_options.generic_plans = true;  // a worker's statements are lookups by key
  auto store = OpenWithBackoff(config.db, store_options, signals);
  if (!store) {
    std::fprintf(stderr, "dismantle worker: %s\n", store.error().ToString().c_str());
    return 1;
  }
  if (!(*store)->shared()) {
    std::fprintf(stderr,
                 "dismantle worker: --db must name a shared store (postgresql://...); on one "
                 "machine with SQLite, `dismantle serve` runs the jobs itself\n");
    return 2;
  }
  JobRunnerOptions options;
  options.workers = std::max(1, config.jobs);
  options.SetLease(config.lease_s);
  options.max_plan_threads =
      config.threads > 0 ? config.threads
                         : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  auto recovered = (*store)->RecoverJobs(options.lost_error_json);
  if (recovered && recovered->requeued + recovered->failed > 0) {
    spdlog::warn("recovered jobs of a lost process: {} requeued, {} failed", recovered->requeued,
                 recovered->failed);
  }
  api::Metrics metrics;
  api::GeometryCache geometry({}, store->get());
  JobRunner runner(**store, metrics, options, &geometry);
  // The check threads: any plan's checks, this worker's own plans' among them.
  TaskWorkerOptions task_options;
  task_options.threads = options.max_plan_threads;
  task_options.lease_renew_s = config.lease_s / 3.0;
  TaskWorker checks(**store, geometry, metrics, task_options);
  checks.Start();
  runner.Start();
  std::printf(
      "dismantle worker %s running %d job(s) at once and %d check thread(s) (database %s)\n",
      (*store)->worker_id().c_str(), options.workers, task_options.threads,
      db::DisplayLocation(config.db).c_str());
  std::fflush(stdout);
  int sig = 0;
  sigwait(&signals, &sig);
  spdlog::info("signal {}: stopping (running jobs go back to the queue)", sig);
  runner.Stop();
  checks.Stop();
  spdlog::info("stopped");
  return 0;
}

}  // namespace dismantle
