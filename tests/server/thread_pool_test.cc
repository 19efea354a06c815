// The worker threads of a plan: every index runs once, a task that throws reaches the caller as
// an exception instead of ending the process, and the threads are kept from batch to batch.
#include "server/thread_pool.h"

#include <atomic>
#include <chrono>
#include <new>
#include <stdexcept>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace dismantle {
namespace {

TEST(ThreadRunnerTest, RunsEveryIndexOnce) {
  ThreadRunner runner(4);
  std::vector<std::atomic<int>> seen(1000);
  runner.ParallelFor(seen.size(), [&](size_t i) {
    ++seen[i];
  });
  for (const std::atomic<int>& s : seen)
    EXPECT_EQ(s.load(), 1);
}

// Before, a throw in a worker thread called std::terminate: one job ended the server.
TEST(ThreadRunnerTest, AThrowingTaskReachesTheCallerAfterEveryThreadStops) {
  for (int threads : {1, 2, 4}) {
    SCOPED_TRACE(threads);
    ThreadRunner runner(threads);
    std::atomic<int> ran{0};
    EXPECT_THROW(runner.ParallelFor(100,
                                    [&](size_t i) {
                                      ++ran;
                                      if (i == 3) throw std::bad_alloc();
                                    }),
                 std::bad_alloc);
    EXPECT_LE(ran.load(), 100);
    EXPECT_GE(ran.load(), 4);
    // The runner is usable afterwards.
    std::atomic<int> again{0};
    runner.ParallelFor(10, [&](size_t) {
      ++again;
    });
    EXPECT_EQ(again.load(), 10);
  }
}

// A plan's levels are batches: before, each one started and joined threads of its own (a plan
// on a remote store started 64 per level).
TEST(ThreadRunnerTest, KeepsItsThreadsFromBatchToBatch) {
  ThreadRunner runner(4);
  // A thread's thread_local starts false (ids and stacks of joined threads are reused).
  static thread_local bool counted = false;
  std::atomic<int> threads{0};
  for (int batch = 0; batch < 20; ++batch) {
    runner.ParallelFor(8, [&](size_t) {
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      if (!counted) {
        counted = true;
        ++threads;
      }
    });
  }
  EXPECT_LE(threads.load(), 4);  // the caller and 3 threads of the runner
  EXPECT_GE(threads.load(), 2);  // and they did take part
}

TEST(ThreadRunnerTest, ATaskMayRunABatchOfItsOwn) {
  ThreadRunner runner(2);
  std::atomic<int> ran{0};
  runner.ParallelFor(4, [&](size_t) {
    runner.ParallelFor(4, [&](size_t) {
      ++ran;
    });
  });
  EXPECT_EQ(ran.load(), 16);
}

TEST(ThreadRunnerTest, BatchesFromSeveralThreadsAtOnceEachRunEveryIndexOnce) {
  ThreadRunner runner(3);
  std::vector<std::atomic<int>> a(2000), b(2000);
  std::thread other([&] {
    runner.ParallelFor(b.size(), [&](size_t i) {
      ++b[i];
    });
  });
  runner.ParallelFor(a.size(), [&](size_t i) {
    ++a[i];
  });
  other.join();
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].load(), 1);
    EXPECT_EQ(b[i].load(), 1);
  }
}

}  // namespace
}  // namespace dismantle
