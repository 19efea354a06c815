// Tests across processes and threads: the lock file, kill -9 during commits, concurrent reads.

#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <sys/wait.h>

#include "db/store.h"
#include "tests/db/store_test_util.h"
#include "tests/db/temp_dir.h"

namespace dismantle::db {
namespace {

using testing::MakeJob;
using testing::MakeScene;
using testing::TempDir;

using Clock = std::chrono::steady_clock;

// Another process cannot open a database this process holds; the error names the lock file.
TEST(StoreLock, OtherProcessIsRefused) {
  TempDir dir;
  const std::string path = dir.File("locked.db");
  Result<std::unique_ptr<Store>> dut = Store::Open(path);
  ASSERT_TRUE(dut) << dut.error().ToString();

  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // The child never touches the parent's connections and leaves with _exit.
    Result<std::unique_ptr<Store>> second = Store::Open(path);
    int code = 1;
    if (!second && second.error().code == ErrorCode::kFailedPrecondition &&
        second.error().message.find(path + ".lock") != std::string::npos &&
        second.error().message.find("pid " + std::to_string(::getppid())) != std::string::npos) {
      code = 0;
    }
    ::_exit(code);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "the child's Open did not fail as expected";

  // The child's exit did not release the parent's lock.
  EXPECT_FALSE(Store::Open(path));
  dut->reset();
  EXPECT_TRUE(Store::Open(path));
}

// Reads everything available on `fd` into `out` until `deadline` (or EOF when deadline is
// max()). Returns false at EOF.
bool ReadUntil(int fd, std::string& out, Clock::time_point deadline) {
  char buffer[4096];
  for (;;) {
    int timeout_ms = -1;
    if (deadline != Clock::time_point::max()) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) return true;
      timeout_ms = static_cast<int>(left);
    }
    pollfd pfd{fd, POLLIN, 0};
    const int ready = ::poll(&pfd, 1, timeout_ms);
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) return true;
    const ssize_t n = ::read(fd, buffer, sizeof(buffer));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    out.append(buffer, static_cast<size_t>(n));
  }
}

// A child enqueues jobs in a loop and reports each acknowledged id; the parent kills it with
// SIGKILL after a random delay (fixed seed). Every acknowledged job must be there after the
// restart, and the file must pass integrity_check, 20 times over.
TEST(StoreCrash, AcknowledgedJobsSurviveKill9) {
  TempDir dir;
  const std::string path = dir.File("crash.db");
  {
    Result<std::unique_ptr<Store>> store = Store::Open(path);
    ASSERT_TRUE(store) << store.error().ToString();
    DB_ASSERT_OK((*store)->PutScene(MakeScene("scene")));
  }
  std::mt19937 rng(20240611);
  std::uniform_int_distribution<int> delay_ms(15, 120);
  std::vector<std::string> acknowledged;
  int killed_mid_line = 0;
  for (int round = 0; round < 20; ++round) {
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      ::close(fds[0]);
      Result<std::unique_ptr<Store>> store = Store::Open(path);
      if (!store) ::_exit(2);
      for (int i = 0;; ++i) {
        JobRecord job = MakeJob("scene");
        if (i % 3 == 0)
          job.idempotency_key = "round-" + std::to_string(round) + "-" + std::to_string(i);
        Result<JobRecord> queued = (*store)->EnqueueJob(job);
        if (!queued) ::_exit(3);
        // Acknowledge only after EnqueueJob returned, exactly like the HTTP 202.
        const std::string line = queued->id + "\n";
        if (::write(fds[1], line.data(), line.size()) != static_cast<ssize_t>(line.size())) {
          ::_exit(4);
        }
      }
    }
    ::close(fds[1]);
    std::string received;
    ReadUntil(fds[0], received, Clock::now() + std::chrono::milliseconds(delay_ms(rng)));
    ::kill(child, SIGKILL);
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ReadUntil(fds[0], received, Clock::time_point::max());
    ::close(fds[0]);
    ASSERT_TRUE(WIFSIGNALED(status)) << "child exited early with " << WEXITSTATUS(status);

    // Only whole lines are acknowledgements; a torn last line is discarded.
    size_t start = 0;
    for (size_t end; (end = received.find('\n', start)) != std::string::npos; start = end + 1) {
      acknowledged.push_back(received.substr(start, end - start));
    }
    if (start != received.size()) ++killed_mid_line;

    Result<std::unique_ptr<Store>> store = Store::Open(path);
    ASSERT_TRUE(store) << "round " << round << ": " << store.error().ToString();
    DB_ASSERT_OK_AND_ASSIGN(check, (*store)->IntegrityCheck());
    ASSERT_EQ(check, "ok") << "round " << round;
    for (const std::string& id : acknowledged) {
      Result<JobRecord> job = (*store)->GetJob(id);
      ASSERT_TRUE(job) << "round " << round << ": acknowledged job " << id << " lost";
      EXPECT_EQ(job->state, JobState::kQueued);
    }
  }
  std::printf("crash test: %zu acknowledged jobs over 20 kills, all present\n",
              acknowledged.size());
  EXPECT_GT(acknowledged.size(), 20u);
}

// Four threads read (get, list, count, graph summaries) while one thread runs jobs through
// their whole life; no call fails, and a reader never sees a finished job without its graph.
TEST(StoreConcurrency, ReadersWhileWriting) {
  TempDir dir;
  Result<std::unique_ptr<Store>> opened = Store::Open(dir.File("concurrent.db"));
  ASSERT_TRUE(opened) << opened.error().ToString();
  Store& dut = **opened;
  DB_ASSERT_OK(dut.PutScene(MakeScene("s1")));
  DB_ASSERT_OK_AND_ASSIGN(first, dut.EnqueueJob(MakeJob("s1")));

  std::atomic<bool> done{false};
  std::atomic<int> errors{0};
  std::atomic<int> reads{0};
  std::string first_error;
  std::mutex first_error_mutex;
  auto record = [&](const Error& error) {
    if (errors.fetch_add(1) == 0) {
      std::lock_guard lock(first_error_mutex);
      first_error = error.ToString();
    }
  };

  std::thread writer([&] {
    for (int i = 0; i < 60 && errors.load() == 0; ++i) {
      Result<JobRecord> queued = dut.EnqueueJob(MakeJob("s1"));
      if (!queued) return record(queued.error());
      Result<std::optional<JobRecord>> claimed = dut.ClaimNextJob();
      if (!claimed || !*claimed) {
        return record(claimed ? Error{ErrorCode::kInternal, "nothing to claim", {}}
                              : claimed.error());
      }
      Result<bool> progress = dut.UpdateJobProgress((*claimed)->id, R"({"level":1})");
      if (!progress) return record(progress.error());
      GraphRecord graph;
      for (uint64_t m = 0; m < 2000; ++m)
        graph.nodes.push_back({m, Decision::kSimulated});
      Result<bool> finished =
          dut.FinishJob((*claimed)->id, JobState::kSucceeded, "{}", "", "", graph);
      if (!finished) return record(finished.error());
    }
    done = true;
  });
  std::vector<std::thread> readers;
  for (int t = 0; t < 4; ++t) {
    readers.emplace_back([&, t] {
      while (!done.load() && errors.load() == 0) {
        Result<Page<JobRecord>> page = dut.ListJobs(t % 2 == 0 ? "s1" : "", 10, "");
        if (!page) return record(page.error());
        for (const JobRecord& job : page->items) {
          if (job.state != JobState::kSucceeded) continue;
          Result<GraphRecord> graph = dut.GetGraphSummary(job.graph_id);
          if (!graph) return record(graph.error());
          if (graph->node_count != 2000) {
            return record(Error{ErrorCode::kInternal, "partial graph", {}});
          }
        }
        Result<JobRecord> job = dut.GetJob(first.id);
        if (!job) return record(job.error());
        Result<std::pair<int64_t, int64_t>> counts = dut.CountLiveJobs();
        if (!counts) return record(counts.error());
        if (counts->first + counts->second < 0) return;
        reads.fetch_add(1);
      }
    });
  }
  writer.join();
  for (std::thread& reader : readers)
    reader.join();
  EXPECT_EQ(errors.load(), 0) << first_error;
  EXPECT_TRUE(done.load());
  EXPECT_GT(reads.load(), 0);
  EXPECT_EQ(dut.IntegrityCheck().value(), "ok");
}

// Not run by default: prints commits per second on this disk for the durable path
// (synchronous=FULL: EnqueueJob) and the cheap one (NORMAL: UpdateJobProgress), and how long a
// read takes while a large graph is being written.
// Run: db_tests --gtest_also_run_disabled_tests --gtest_filter='*CommitRates*'
TEST(StoreBench, DISABLED_CommitRates) {
  TempDir dir;
  Result<std::unique_ptr<Store>> opened = Store::Open(dir.File("bench.db"));
  ASSERT_TRUE(opened) << opened.error().ToString();
  Store& dut = **opened;
  DB_ASSERT_OK(dut.PutScene(MakeScene("s1")));
  constexpr int kCommits = 500;
  auto start = Clock::now();
  for (int i = 0; i < kCommits; ++i)
    DB_ASSERT_OK(dut.EnqueueJob(MakeJob("s1")));
  const double full_s = std::chrono::duration<double>(Clock::now() - start).count();
  DB_ASSERT_OK_AND_ASSIGN(job, dut.ClaimNextJob());
  start = Clock::now();
  for (int i = 0; i < kCommits; ++i) {
    DB_ASSERT_OK(dut.UpdateJobProgress(job->id, "{\"i\":" + std::to_string(i) + "}"));
  }
  const double normal_s = std::chrono::duration<double>(Clock::now() - start).count();

  GraphRecord graph;
  for (uint64_t m = 0; m < 2'000'000; ++m)
    graph.nodes.push_back({m, Decision::kSimulated});
  std::atomic<bool> writing{true};
  double max_read_ms = 0;
  int read_count = 0;
  std::thread reader([&] {
    while (writing.load()) {
      const auto t0 = Clock::now();
      if (!dut.GetJob(job->id)) break;
      max_read_ms = std::max(max_read_ms,
                             std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      ++read_count;
    }
  });
  start = Clock::now();
  DB_ASSERT_OK(dut.FinishJob(job->id, JobState::kSucceeded, "{}", "", "", graph));
  const double graph_s = std::chrono::duration<double>(Clock::now() - start).count();
  writing = false;
  reader.join();
  std::printf("EnqueueJob (FULL):          %7.0f commits/s (%d in %.2f s)\n", kCommits / full_s,
              kCommits, full_s);
  std::printf("UpdateJobProgress (NORMAL): %7.0f commits/s (%d in %.2f s)\n", kCommits / normal_s,
              kCommits, normal_s);
  std::printf("FinishJob with 2M nodes:    %.2f s; %d reads meanwhile, slowest %.2f ms\n", graph_s,
              read_count, max_read_ms);
}

}  // namespace
}  // namespace dismantle::db
