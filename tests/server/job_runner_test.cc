// The job runner on a shared store (server/job_runner.h), on the tests' PostgreSQL.

#include "server/job_runner.h"

#include <chrono>
#include <thread>

#include <gtest/gtest.h>

#include "api/metrics.h"
#include "tests/db/store_test_util.h"
#include "tests/support/test_postgres.h"

namespace dismantle {
namespace {

// A job queued through another process (a server with --workers 0) starts at once: its change
// notification wakes the runner, which does not wait for its next look at the queue.
TEST(JobRunnerTest, AJobQueuedElsewhereStartsWithoutWaitingForThePoll) {
  Result<std::string> url = testing::CreateTestDatabase();
  ASSERT_TRUE(url) << url.error().ToString();
  auto here = db::Store::Open(*url);
  auto elsewhere = db::Store::Open(*url);
  ASSERT_TRUE(here && elsewhere);
  DB_ASSERT_OK((*elsewhere)->PutScene(db::testing::MakeScene("s1")));
  api::Metrics metrics;
  JobRunnerOptions options;
  options.poll_interval_s = 120;
  JobRunner runner(**here, metrics, options);
  runner.Start();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // it found nothing and sleeps
  const auto queued = std::chrono::steady_clock::now();
  DB_ASSERT_OK_AND_ASSIGN(job, (*elsewhere)->EnqueueJob(db::testing::MakeJob("s1")));
  db::JobState state = db::JobState::kQueued;
  while (state == db::JobState::kQueued &&
         std::chrono::steady_clock::now() - queued < std::chrono::seconds(20)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    DB_ASSERT_OK_AND_ASSIGN(now, (*elsewhere)->GetJob(job.id));
    state = now.state;
  }
  EXPECT_NE(state, db::JobState::kQueued) << "not started within 20 s (the poll is 120 s)";
  runner.Stop();
}

}  // namespace
}  // namespace dismantle
