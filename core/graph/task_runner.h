#pragma once
// Where the graph search runs independent work (optimization D). core/ owns no threads: the
// process supplies a runner (server/thread_pool.h); SerialRunner runs everything in place.

#include <cstddef>
#include <functional>

namespace dismantle {

/// Runs batches of independent tasks.
class TaskRunner {
 public:
  virtual ~TaskRunner() = default;
  /// Calls fn(i) for every i in [0, count), possibly concurrently, and returns when all are
  /// done. fn must not throw.
  virtual void ParallelFor(size_t count, const std::function<void(size_t)>& fn) = 0;
  /// How many tasks may run at once.
  virtual int concurrency() const = 0;
  /// True for a runner that spreads a plan's checks over other processes (server/
  /// remote_checks.h): it gets each level's checks at once even without optimization D, which
  /// otherwise runs them one after the other here. Outcomes keep their slots, so the graph is
  /// the same.
  virtual bool spreads_checks() const { return false; }
};

/// Runs tasks one after the other on the calling thread.
class SerialRunner final : public TaskRunner {
 public:
  void ParallelFor(size_t count, const std::function<void(size_t)>& fn) override {
    for (size_t i = 0; i < count; ++i)
      fn(i);
  }
  int concurrency() const override { return 1; }
};

}  // namespace dismantle
