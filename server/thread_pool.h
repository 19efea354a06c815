#pragma once
// A TaskRunner on real threads, for optimization D.

#include "core/graph/task_runner.h"

namespace dismantle {

/// Runs each batch on up to `threads` threads (the calling thread is one of them). A task that
/// throws stops the batch: the remaining indices are skipped, every thread is joined, and the
/// first exception is rethrown to the caller.
class ThreadRunner final : public TaskRunner {
 public:
  explicit ThreadRunner(int threads);
  void ParallelFor(size_t count, const std::function<void(size_t)>& fn) override;
  int concurrency() const override { return threads_; }

 private:
  int threads_;
};

}  // namespace dismantle
