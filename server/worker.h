#pragma once
// `dismantle worker`: a process that runs jobs from a shared store (PostgreSQL) and nothing
// else, on any machine that reaches the database. Jobs are claimed under a lease that the
// worker renews; a worker that dies loses its leases and its jobs are claimed again.

#include <string>

namespace dismantle {

struct WorkerConfig {
  std::string db;         ///< a postgresql:// URL
  int jobs = 1;           ///< jobs run at once
  int threads = 0;        ///< the most check threads one plan uses here; 0: the machine's cores
  double lease_s = 30.0;  ///< how long a job's lease lasts without renewal
  std::string log_level = "info";
};

/// This process's worker id on a shared store: "<host>-<pid>-<4 random hex digits>", readable in
/// /metrics and the logs, unique across restarts.
std::string ProcessWorkerId();

/// Runs jobs until SIGTERM/SIGINT, then puts the running ones back in the queue. Returns the
/// exit code: 0 after a graceful stop, 2 for a store that is not shared (SQLite).
int RunWorker(const WorkerConfig& config);

}  // namespace dismantle
