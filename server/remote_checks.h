#pragma once
// A plan's stability checks as tasks in a shared store (the plan side of TaskWorker): each
// check the search asks for is published (in batches) and its outcome awaited, so the checks
// of one level run on every worker at once. Many checks wait at a time: the runner lets the
// search ask for up to kInFlight of them concurrently (core/ is unchanged: it sees a
// TaskRunner and a CheckServices::remote).

#include <condition_variable>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "core/planning/check_services.h"
#include "db/store.h"
#include "server/thread_pool.h"

namespace dismantle {

/// Runs each batch on up to `threads` threads that mostly wait for remote checks.
class SpreadingRunner final : public TaskRunner {
 public:
  explicit SpreadingRunner(int threads) : threads_(threads) {}
  void ParallelFor(size_t count, const std::function<void(size_t)>& fn) override {
    threads_.ParallelFor(count, fn);
  }
  int concurrency() const override { return threads_.concurrency(); }
  bool spreads_checks() const override { return true; }

 private:
  ThreadRunner threads_;
};

class RemoteChecks {
 public:
  /// Checks the tasks wait for at once.
  static constexpr int kInFlight = 64;

  /// The checks of plan `job_id` (request `request_json`) on scene `scene_id`, keyed by
  /// `check_key` (api::CheckKey), up to `in_flight` at once. Starts the threads that publish
  /// and collect.
  RemoteChecks(db::Store& store, std::string job_id, std::string scene_id, std::string request_json,
               std::string check_key, int in_flight = kInFlight);

  /// For a graph plan without optimizations A, B and C: the next level checks every child of
  /// each stable configuration (Algorithm 1), so a child is published as soon as its parent is
  /// found stable, unless `memory` remembers it. A level's last checks then no longer leave
  /// the other workers idle: they run checks of the next levels meanwhile. Call before the
  /// first check.
  void PublishChildrenOfStable(CheckMemory* memory);
  /// Stops that thread and deletes the plan's tasks that nobody runs.
  ~RemoteChecks();
  RemoteChecks(const RemoteChecks&) = delete;
  RemoteChecks& operator=(const RemoteChecks&) = delete;

  /// For CheckServices::remote.
  RemoteCheckFn Fn();
  /// The runner for the plan: up to `in_flight` checks at once, each mostly waiting.
  TaskRunner& runner() { return runner_; }

 private:
  // One awaited check; its own condition variable, so that an outcome wakes only its waiter.
  struct Slot {
    bool ended = false;
    CheckOutcome outcome;
    std::string error;
    std::condition_variable cv;
  };
  Result<CheckOutcome> Check(uint64_t mask, const CancelToken& cancel);
  void Publish();  // the publisher thread: new checks as tasks, and again every 2 s
  void Collect();  // the collector thread: outcomes, as soon as a task ends somewhere
  // Wakes the checks whose outcomes these are (and publishes the children of stable ones).
  void Apply(const std::vector<db::TaskOutcome>& outcomes);
  // Awaits `mask` (mu_ held) unless it is pending already, and publishes it unless
  // `published` (a worker did); true if it was new.
  bool Add(uint64_t mask, bool published = false);
  // Ends the slot of `o.mask` with its outcome (mu_ held).
  void End(Slot& slot, const db::TaskOutcome& o);

  db::Store& store_;
  const std::string job_id_, scene_id_, request_json_, check_key_;
  const uint64_t subscription_;  // outcomes carried by notifications (Store::TakeTaskOutcomes)
  SpreadingRunner runner_;
  std::mutex mu_;
  std::condition_variable publish_cv_;  // checks to publish, or stopping
  std::condition_variable collect_cv_;  // checks awaited, or stopping
  std::map<uint64_t, Slot> pending_;
  size_t awaited_ = 0;  // slots of pending_ without an outcome
  std::vector<uint64_t> to_publish_;
  // Outcomes of this key that came before their slot: children a worker published with their
  // parent may end before the parent's outcome is applied here. Taken by Add.
  std::map<uint64_t, db::TaskOutcome> early_;
  bool children_ = false;          // PublishChildrenOfStable
  CheckMemory* memory_ = nullptr;  // its remembered outcomes are not published
  bool stopping_ = false;
  std::thread publisher_, collector_;
};

}  // namespace dismantle
