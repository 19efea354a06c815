#include "server/thread_pool.h"

#include <algorithm>
#include <atomic>
#include <exception>

namespace dismantle {

// One ParallelFor call, on its caller's stack: it returns only when no thread of the runner is
// inside it any more and it is out of the queue.
struct ThreadRunner::Batch {
  size_t count = 0;
  const std::function<void(size_t)>* fn = nullptr;
  std::atomic<size_t> next{0};
  std::mutex failure_mu;
  std::exception_ptr failure;  // the first exception of any task
  int helpers = 0;             // the runner's threads working on it (under the runner's mu_)
  std::condition_variable left;
};

ThreadRunner::ThreadRunner(int threads) : threads_(std::max(1, threads)) {}

ThreadRunner::~ThreadRunner() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (std::thread& t : pool_)
    t.join();
}

void ThreadRunner::Work(Batch& batch) {
  for (size_t i = batch.next++; i < batch.count; i = batch.next++) {
    try {
      (*batch.fn)(i);
    } catch (...) {
      // std::bad_alloc from a huge scene, say: the other tasks stop taking indices and it
      // reaches the caller (a job ends failed) instead of std::terminate ending the process.
      std::lock_guard<std::mutex> lock(batch.failure_mu);
      if (!batch.failure) batch.failure = std::current_exception();
      batch.next = batch.count;
    }
  }
}

void ThreadRunner::Serve() {
  std::unique_lock<std::mutex> lock(mu_);
  for (;;) {
    wake_.wait(lock, [&] {
      return stopping_ || !batches_.empty();
    });
    if (stopping_) return;
    Batch* batch = batches_.front();
    if (batch->next >= batch->count) {  // taken up already: its caller removes it too
      batches_.pop_front();
      continue;
    }
    ++batch->helpers;
    lock.unlock();
    Work(*batch);
    lock.lock();
    // Every index of it has been taken: no other thread starts on it.
    if (auto it = std::find(batches_.begin(), batches_.end(), batch); it != batches_.end()) {
      batches_.erase(it);
    }
    if (--batch->helpers == 0) batch->left.notify_all();
  }
}

void ThreadRunner::ParallelFor(size_t count, const std::function<void(size_t)>& fn) {
  if (count == 0) return;
  Batch batch;
  batch.count = count;
  batch.fn = &fn;
  const size_t helpers = std::min<size_t>(static_cast<size_t>(threads_), count) - 1;
  if (helpers > 0) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      while (pool_.size() < static_cast<size_t>(threads_ - 1))
        pool_.emplace_back([this] {
          Serve();
        });
      batches_.push_back(&batch);
    }
    for (size_t i = 0; i < helpers; ++i)
      wake_.notify_one();
  }
  Work(batch);
  if (helpers > 0) {
    std::unique_lock<std::mutex> lock(mu_);
    if (auto it = std::find(batches_.begin(), batches_.end(), &batch); it != batches_.end()) {
      batches_.erase(it);
    }
    batch.left.wait(lock, [&] {
      return batch.helpers == 0;
    });
  }
  if (batch.failure) std::rethrow_exception(batch.failure);
}

}  // namespace dismantle
