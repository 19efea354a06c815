#pragma once
// The check threads of a process on a shared store: any plan's stability checks (db::CheckTask)
// are claimed from the store, run here and their outcomes written back, so one plan's checks
// run on every worker with free threads. Three kinds of thread, so that the check threads only
// compute: a claimer keeps a few claimed tasks ready (claimed in batches), the check threads
// run them, and a writer stores the outcomes (in batches) and tells the plans. Claimed tasks
// run under a lease renewed here; a stop gives the unfinished ones back.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "api/geometry_cache.h"
#include "api/metrics.h"
#include "core/common/cancel.h"
#include "core/planning/plan.h"
#include "db/store.h"

namespace dismantle {

struct TaskWorkerOptions {
  int threads = 1;  ///< checks run at once
  /// Claimed tasks kept waiting for each check thread: enough for about `ready_ms` of checks
  /// (by the mean check time so far), at least 1 and at most `ready_per_thread`. They hide a
  /// claim's round trip behind the checks, and a worker that another one tells it is hungry
  /// (Store::TellHungry) gives back all but one per thread.
  int ready_per_thread = 16;
  double ready_ms = 60;
  /// A claim ahead of the free threads waits until it can take this many tasks: a statement
  /// costs the database more than the rows it claims (about 0.6 ms of its processor time on
  /// this 2-core VM, whatever the rows).
  int claim_batch = 8;
  /// Outcomes wait up to this long, or until `write_batch` of them are found, to be written
  /// together; not when no claimed task is left to run here or a worker told it found no task
  /// (a plan waits for the last checks of its level).
  double write_delay_s = 0.05;
  int write_batch = 32;
  /// A claim ahead of the free threads leaves the queue's last tasks, this many, to workers
  /// with a free thread (so that a level does not end waiting for tasks claimed ahead).
  int leave_for_others = 2;
  double lease_renew_s = 10;  ///< how often the leases of claimed tasks are renewed
  int max_attempts = 3;       ///< a task claimed this often (its workers died) fails
  double idle_wait_s = 1.0;   ///< longest wait for a task notification when the queue is empty
};

class TaskWorker {
 public:
  TaskWorker(db::Store& store, api::GeometryCache& geometry, api::Metrics& metrics,
             TaskWorkerOptions options);
  ~TaskWorker();
  TaskWorker(const TaskWorker&) = delete;
  TaskWorker& operator=(const TaskWorker&) = delete;

  void Start();
  /// Stops the checks in flight, stores the outcomes already found and gives the other claimed
  /// tasks back; joins the threads.
  void Stop();

 private:
  // A scene and plan request as the tasks name them, parsed once.
  struct Prepared {
    Scene scene;
    PlanRequest request;
    std::shared_ptr<const SceneGeometry> geometry;
  };
  using TaskKey = std::pair<std::string, uint64_t>;  // check key, mask

  void ClaimLoop();
  void CheckLoop();
  void WriteLoop();
  void KeepLeases();
  void WatchHunger();          // another worker is hungry: the outcomes held are written at once
  size_t ReadyWanted() const;  // tasks to keep claimed ahead (mu_ held)
  bool AheadDue() const;       // a claim ahead of the free threads is due (mu_ held)
  // The outcome of `task`, or nullopt when the worker stopped in the middle (it goes back).
  std::optional<db::TaskOutcome> Run(const db::CheckTask& task);
  Result<std::shared_ptr<const Prepared>> Prepare(const db::CheckTask& task);
  // Forgets claimed tasks (ended or given back: db::TaskOutcome or db::CheckTask, each names
  // its check key and mask): their leases are no longer renewed.
  template <class Items>
  void Forget(const Items& items);

  db::Store& store_;
  api::GeometryCache& geometry_;
  api::Metrics& metrics_;
  const TaskWorkerOptions options_;
  CancelToken stop_;
  std::atomic<bool> stopping_{false};
  std::vector<std::thread> checkers_;
  std::thread claimer_, writer_, keeper_, hunger_;

  std::mutex mu_;
  std::condition_variable ready_cv_;  // a task is ready, or stopping
  std::condition_variable room_cv_;   // a ready task was taken
  std::condition_variable done_cv_;   // an outcome waits to be written, or the checks ended
  std::deque<db::CheckTask> ready_;
  std::vector<db::TaskOutcome> done_;
  std::vector<db::CheckTask> give_back_;
  std::chrono::steady_clock::time_point first_done_at_;  // when done_ last became non-empty
  bool hungry_ = false;  // some worker found no task for a free thread
  std::chrono::steady_clock::time_point no_ahead_until_;  // tasks were given back to the hungry
  bool claiming_ = false;                                 // the claimer still runs
  int idle_ = 0;                                          // check threads waiting for a task
  double check_ms_mean_ = 0;               // of the checks run so far (moving), 0 before any
  int checking_ = 0;                       // check threads still running
  std::map<TaskKey, db::CheckTask> held_;  // claimed, not ended: leases renewed
  std::map<std::pair<std::string, std::string>, std::shared_ptr<const Prepared>> prepared_;
};

}  // namespace dismantle
