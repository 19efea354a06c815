#include "server/thread_pool.h"

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

namespace dismantle {

ThreadRunner::ThreadRunner(int threads) : threads_(std::max(1, threads)) {}

void ThreadRunner::ParallelFor(size_t count, const std::function<void(size_t)>& fn) {
  // Workers pull indices from one counter; batches are checks of milliseconds or more, so a
  // thread per batch costs nothing next to them and needs no shutdown protocol.
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t i = next++; i < count; i = next++)
      fn(i);
  };
  const size_t extra = std::min<size_t>(static_cast<size_t>(threads_), count);
  std::vector<std::thread> workers;
  for (size_t t = 1; t < extra; ++t)
    workers.emplace_back(work);
  work();
  for (std::thread& w : workers)
    w.join();
}

}  // namespace dismantle
