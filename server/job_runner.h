#pragma once
// The bounded pool of plan workers: each claims the oldest queued job from the store, runs it
// with its own thread runner (optimization D), reports progress, honours cancellation and
// writes the result. Simulations never run on HTTP threads.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "api/geometry_cache.h"
#include "api/metrics.h"
#include "api/service.h"
#include "core/common/cancel.h"
#include "db/store.h"

namespace dismantle {

struct JobRunnerOptions {
  int workers = 1;                         ///< jobs run at once
  double progress_store_interval_s = 1.0;  ///< how often progress is written to the store
  double poll_interval_s = 1.0;            ///< look for queued jobs this often even without Wake()
  int finish_attempts = 3;                 ///< tries to store a job's end before failing it
  double finish_retry_s = 0.5;             ///< pause between those tries
  /// A shared store that is unreachable (kUnavailable) is tried again, with backoff, this long.
  double unavailable_retry_s = 30.0;
  /// A shared store: a plan's checks run as tasks on every worker (server/remote_checks.h)
  /// instead of on this process's threads.
  bool spread_checks = true;
  /// The most check threads one plan uses here (a plan asking for more gets this); 0: no cap.
  int max_plan_threads = 0;
  // A shared store (PostgreSQL): how often this process renews the leases of its jobs, looks for
  // cancels requested through other servers, and recovers jobs whose lease ran out.
  double lease_renew_s = 10.0;
  double cancel_poll_s = 1.0;
  double recover_interval_s = 5.0;
  /// Sets the three intervals above for leases of `lease_s` seconds.
  void SetLease(double lease_s) {
    lease_renew_s = lease_s / 3.0;
    recover_interval_s = std::min(5.0, lease_s / 2.0);
  }
  /// The error of a job that was lost on its every attempt.
  std::string lost_error_json =
      R"({"type":"urn:dismantle:problem:worker-lost","title":"Worker lost","status":500,)"
      R"("detail":"the process that ran this job stopped, on every attempt"})";
};

class JobRunner final : public api::JobControl {
 public:
  /// Plans take their scene's geometry from `geometry` (may be null: built per plan). A plan's
  /// check tasks go through `tasks` (null: `store`), a store of the same database whose
  /// connections are planned for them (serve.cc).
  JobRunner(db::Store& store, api::Metrics& metrics, JobRunnerOptions options,
            api::GeometryCache* geometry = nullptr, db::Store* tasks = nullptr);
  ~JobRunner() override;

  /// Starts the workers (none when options.workers is 0: this process only serves) and, on a
  /// shared store, the keeper of leases, remote cancels and lost jobs, and a watcher that wakes
  /// the workers when any process queues a job (a job posted to another server starts at
  /// once, not at the next poll).
  void Start();
  /// Stops taking jobs, cancels the running ones, puts them back in the queue (they run again
  /// at the next start) and joins the workers.
  void Stop();

  void Wake() override;
  void Cancel(const std::string& job_id) override;
  std::optional<std::string> LiveProgress(const std::string& job_id) override;

 private:
  // A job whose end could not be stored: failed with `error_json` as soon as the store allows.
  struct Unstored {
    std::string job_id;
    std::string error_json;
  };
  std::vector<Unstored> unstored_;  // guarded by mu_
  struct Running {
    CancelToken cancel;
    std::string progress_json;
    bool user_cancel = false;
    bool lease_lost = false;  // another process holds the job now: store nothing
  };
  void WorkerLoop();
  // Shared stores: renews leases, applies cancels requested elsewhere, recovers lost jobs.
  void KeeperLoop();
  // Shared stores: Wake() when any process told that a job became queued (WaitForQueuedJob).
  void WatchJobs();
  // The threads of a plan that asked for `requested`.
  int PlanThreads(int requested) const;
  void RunJob(const db::JobRecord& job);
  // Fails the jobs whose end could not be stored (kept in unstored_), once the store takes it.
  void RetryUnstored();

  db::Store& store_;
  db::Store& tasks_;
  api::Metrics& metrics_;
  JobRunnerOptions options_;
  api::GeometryCache* const geometry_;
  std::mutex mu_;
  std::condition_variable wake_;
  std::condition_variable keeper_wake_;
  bool stopping_ = false;
  int wakes_ = 0;
  std::map<std::string, Running> running_;
  std::vector<std::thread> threads_;
  std::thread keeper_;
  std::thread watcher_;
  std::atomic<std::chrono::steady_clock::time_point> last_checkpoint_{
      std::chrono::steady_clock::now()};
};

}  // namespace dismantle
