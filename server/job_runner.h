#pragma once
// The bounded pool of plan workers: each claims the oldest queued job from the store, runs it
// with its own thread runner (optimization D), reports progress, honours cancellation and
// writes the result. Simulations never run on HTTP threads.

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
};

class JobRunner final : public api::JobControl {
 public:
  /// Plans take their scene's geometry from `geometry` (may be null: built per plan).
  JobRunner(db::Store& store, api::Metrics& metrics, JobRunnerOptions options,
            api::GeometryCache* geometry = nullptr);
  ~JobRunner() override;

  /// Starts the workers.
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
  };
  void WorkerLoop();
  void RunJob(const db::JobRecord& job);
  // Fails the jobs whose end could not be stored (kept in unstored_), once the store takes it.
  void RetryUnstored();

  db::Store& store_;
  api::Metrics& metrics_;
  JobRunnerOptions options_;
  api::GeometryCache* const geometry_;
  std::mutex mu_;
  std::condition_variable wake_;
  bool stopping_ = false;
  int wakes_ = 0;
  std::map<std::string, Running> running_;
  std::vector<std::thread> threads_;
  std::atomic<std::chrono::steady_clock::time_point> last_checkpoint_{
      std::chrono::steady_clock::now()};
};

}  // namespace dismantle
