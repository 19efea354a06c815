#include "server/worker.h"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <thread>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "api/geometry_cache.h"
#include "api/metrics.h"
#include "db/store.h"
#include "server/job_runner.h"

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

int RunWorker(const WorkerConfig& config) {
  auto logger = spdlog::stderr_color_mt("dismantle");
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(config.log_level));

  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  signal(SIGPIPE, SIG_IGN);

  db::StoreOptions store_options;
  store_options.lease_ms = static_cast<int64_t>(config.lease_s * 1000);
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
  runner.Start();
  std::printf(
      "dismantle worker running %d job(s) at once, %d check thread(s) per plan (database %s)\n",
      options.workers, options.max_plan_threads, db::DisplayLocation(config.db).c_str());
  std::fflush(stdout);
  int sig = 0;
  sigwait(&signals, &sig);
  spdlog::info("signal {}: stopping (running jobs go back to the queue)", sig);
  runner.Stop();
  spdlog::info("stopped");
  return 0;
}

}  // namespace dismantle
