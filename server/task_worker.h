#pragma once
// The check threads of a process on a shared store: each claims a batch of the stability
// checks that any plan published (db::CheckTask), runs them here and writes the outcomes back,
// so one plan's checks run on every worker with free threads. Claimed tasks run under a lease
// renewed here; a stop gives the unfinished ones back.

#include <atomic>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "api/geometry_cache.h"
#include "api/metrics.h"
#include "core/common/cancel.h"
#include "core/planning/plan.h"
#include "db/store.h"

namespace dismantle {

struct TaskWorkerOptions {
  int threads = 1;            ///< checks run at once
  int batch = 4;              ///< tasks one thread claims at a time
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
  /// Stops the checks in flight and gives their tasks back; joins the threads.
  void Stop();

 private:
  // A scene and plan request as the tasks name them, parsed once.
  struct Prepared {
    Scene scene;
    PlanRequest request;
    std::shared_ptr<const SceneGeometry> geometry;
  };
  void Loop();
  void KeepLeases();
  // The outcome of `task`, or nullopt when the worker stopped in the middle (it goes back).
  std::optional<db::TaskOutcome> Run(const db::CheckTask& task);
  Result<std::shared_ptr<const Prepared>> Prepare(const db::CheckTask& task);

  db::Store& store_;
  api::GeometryCache& geometry_;
  api::Metrics& metrics_;
  const TaskWorkerOptions options_;
  CancelToken stop_;
  std::atomic<bool> stopping_{false};
  std::vector<std::thread> threads_;
  std::thread keeper_;

  std::mutex mu_;
  std::list<db::CheckTask> in_flight_;  // claimed, not ended: their leases are renewed
  std::map<std::pair<std::string, std::string>, std::shared_ptr<const Prepared>> prepared_;
};

}  // namespace dismantle
