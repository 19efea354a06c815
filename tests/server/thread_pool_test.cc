// The worker threads of a plan: every index runs once, and a task that throws reaches the
// caller as an exception instead of ending the process.
#include "server/thread_pool.h"

#include <atomic>
#include <new>
#include <stdexcept>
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

}  // namespace
}  // namespace dismantle
