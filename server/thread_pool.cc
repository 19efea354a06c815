#include "server/thread_pool.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace dismantle {

ThreadRunner::ThreadRunner(int threads) : threads_(std::max(1, threads)) {}

void ThreadRunner::ParallelFor(size_t count, const std::function<void(size_t)>& fn) {
  // Workers pull indices from one counter; batches are checks of milliseconds or more, so a
  // thread per batch costs nothing next to them and needs no shutdown protocol.
  std::atomic<size_t> next{0};
  // The first exception of any task (std::bad_alloc from a huge scene, say): the other tasks
  // stop taking indices, every thread is joined, and it is rethrown here, so it reaches the
  // caller (a job ends failed) instead of std::terminate ending the process.
  std::mutex mu;
  std::exception_ptr failure;
  auto work = [&] {
    for (size_t i = next++; i < count; i = next++) {
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (!failure) failure = std::current_exception();
        next = count;
      }
    }
  };
  const size_t extra = std::min<size_t>(static_cast<size_t>(threads_), count);
  std::vector<std::thread> workers;
  for (size_t t = 1; t < extra; ++t)
    workers.emplace_back(work);
  work();
  for (std::thread& w : workers)
    w.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace dismantle
