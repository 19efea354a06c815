#pragma once
// A TaskRunner on real threads, for optimization D and for the threads of a plan that wait for
// its checks on other workers.

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "core/graph/task_runner.h"

namespace dismantle {

/// Runs each batch on up to `threads` threads: the calling thread and threads of its own, which
/// start with the first batch and live as long as the runner (a plan's levels are batches, and
/// a thread started for each one costs a stack's mapping and unmapping every time). A task that
/// throws stops the batch: the remaining indices are skipped, the tasks running end, and the
/// first exception is rethrown to the caller. Batches may be run from several threads at once,
/// and a task may run a batch of its own (its caller runs it if every thread is busy).
class ThreadRunner final : public TaskRunner {
 public:
  explicit ThreadRunner(int threads);
  ~ThreadRunner() override;
  ThreadRunner(const ThreadRunner&) = delete;
  ThreadRunner& operator=(const ThreadRunner&) = delete;

  void ParallelFor(size_t count, const std::function<void(size_t)>& fn) override;
  int concurrency() const override { return threads_; }

 private:
  struct Batch;
  static void Work(Batch& batch);  // runs the batch's next indices until none is left
  void Serve();                    // a thread of the runner: helps with the oldest batch

  const int threads_;
  std::mutex mu_;
  std::condition_variable wake_;  // a batch was queued, or the runner is stopping
  std::deque<Batch*> batches_;    // batches that may have indices left, oldest first
  std::vector<std::thread> pool_;
  bool stopping_ = false;
};

}  // namespace dismantle
