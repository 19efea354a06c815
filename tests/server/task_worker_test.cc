// TaskWorker on the tests' PostgreSQL, with this test as a second worker: a worker keeps tasks
// claimed ahead of its check thread, and gives back all but one per thread when another worker
// tells it is hungry, so that the queue's last checks do not wait behind one worker's checks.

#include "server/task_worker.h"

#include <chrono>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "api/geometry_cache.h"
#include "api/metrics.h"
#include "api/scene_json.h"
#include "db/store.h"
#include "tests/support/scene_families.h"
#include "tests/support/test_postgres.h"

namespace dismantle {
namespace {

// Tasks of `worker` in `state`.
int64_t Count(db::Store& store, const std::string& state, const std::string& worker) {
  auto counts = store.CountTasks();
  if (!counts) return -1;
  int64_t n = 0;
  for (const auto& row : counts->tasks)
    if (row.state == state && (worker.empty() || row.worker == worker)) n += row.count;
  return n;
}

// Waits up to 30 s for `done`.
template <class F>
bool Eventually(F done) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return done();
}

// A five-course wall of ten bricks, stored as scene "wall".
testing::Case PutWall(db::Store& store) {
  testing::Case wall = testing::BrickWall(10, testing::WallRemoval::kNone, 5);
  db::SceneRecord scene;
  scene.id = "wall";
  scene.name = "wall";
  scene.bodies = static_cast<int>(wall.scene.bodies.size());
  scene.json = SceneToJson(wall.scene);
  EXPECT_TRUE(store.PutScene(scene));
  return wall;
}

// One check thread, up to 4 tasks kept ahead of it, claimed 2 or more at a time, the queue's
// last 2 left to other workers.
TaskWorkerOptions OneThreadFourAhead() {
  TaskWorkerOptions options;
  options.threads = 1;
  options.ready_per_thread = 4;
  options.claim_batch = 2;
  options.leave_for_others = 2;
  return options;
}

TEST(TaskWorkerTest, HungryWorkerGetsTheTasksClaimedAhead) {
  Result<std::string> url = testing::CreateTestDatabase();
  ASSERT_TRUE(url) << url.error().ToString();
  db::StoreOptions options_a, options_b;  // two workers (a process's id is its host and pid)
  options_a.worker_id = "worker-a";
  options_b.worker_id = "worker-b";
  auto mine = db::Store::Open(*url, options_a);
  auto theirs = db::Store::Open(*url, options_b);
  ASSERT_TRUE(mine && theirs);
  uint64_t jobs = 0;
  (void)(*theirs)->WaitForJobChange(&jobs, 2000);  // settle: its listener is connected

  // Checks of a five-course wall over a minute of simulated time: seconds each, so that
  // the worker still holds what it claimed when the other one tells it is hungry.
  const testing::Case wall = PutWall(**mine);
  const std::string request =
      R"({"optimizations": "none", "threads": 1, "stability": {"simulated_time": 60}})";
  // The whole wall (stable: simulated to the end) five times, as the checks of five keys.
  std::vector<db::CheckTask> tasks;
  for (char k = 'a'; k < 'f'; ++k)
    tasks.push_back(db::CheckTask{std::string(64, k), wall.mask, "job1", "wall", request, 0});
  ASSERT_TRUE((*mine)->PublishTasks(tasks));

  // One check thread, up to 4 tasks kept ahead, the queue's last 2 left to others: it claims 3.
  api::GeometryCache geometry({}, mine->get());
  api::Metrics metrics;
  TaskWorkerOptions options = OneThreadFourAhead();
  TaskWorker worker(**mine, geometry, metrics, options);
  worker.Start();
  const std::string me = (*mine)->worker_id();
  ASSERT_TRUE(Eventually([&] {
    return Count(**mine, "running", me) == 3;
  })) << Count(**mine, "running", me);
  EXPECT_EQ(Count(**mine, "queued", ""), 2);

  // The other worker takes the last two, finds nothing more and tells it is hungry: one of the
  // two tasks waiting behind the running check comes back to the queue.
  auto last = (*theirs)->ClaimTasks(5, 0);
  ASSERT_TRUE(last);
  EXPECT_EQ(last->size(), 2u);
  ASSERT_TRUE((*theirs)->TellHungry());
  std::vector<db::CheckTask> given;
  ASSERT_TRUE(Eventually([&] {
    auto claimed = (*theirs)->ClaimTasks(5, 0);
    if (claimed) given.insert(given.end(), claimed->begin(), claimed->end());
    return !given.empty();
  }));
  EXPECT_EQ(given.size(), 1u);
  EXPECT_EQ(given[0].attempts, 1);             // a task given back is not an attempt of its own
  EXPECT_EQ(Count(**mine, "running", me), 2);  // one checked, one waiting for the thread
  worker.Stop();
  EXPECT_EQ(Count(**mine, "running", me), 0);  // what it had not ended went back
}

// A claim that drains the queue (but the tasks it leaves to others) is the last one until new
// tasks come: a claim ahead into a drained queue would find nothing and cost the database a
// statement (before: one every 5 to 100 ms while the check thread ran).
TEST(TaskWorkerTest, NoClaimIntoADrainedQueueUntilNewTasksCome) {
  Result<std::string> url = testing::CreateTestDatabase();
  ASSERT_TRUE(url) << url.error().ToString();
  auto mine = db::Store::Open(*url, db::StoreOptions{});
  ASSERT_TRUE(mine) << mine.error().ToString();
  // Every UPDATE statement on tasks but outcome writes counted: claims (even one that finds
  // nothing) and renewals.
  ASSERT_TRUE(testing::PostgresQuery(
      *url,
      "CREATE TABLE updates (n bigint); INSERT INTO updates VALUES (0); "
      "CREATE FUNCTION count_update() RETURNS trigger LANGUAGE plpgsql AS "
      "$$ BEGIN IF NOT EXISTS (SELECT 1 FROM changed WHERE state <> 'running') THEN "
      "UPDATE updates SET n = n + 1; END IF; RETURN NULL; END $$; "
      "CREATE TRIGGER counted AFTER UPDATE ON tasks REFERENCING NEW TABLE AS changed "
      "FOR EACH STATEMENT EXECUTE FUNCTION count_update()"));
  const auto updates = [&] {
    auto n = testing::PostgresQuery(*url, "SELECT n FROM updates");
    return n ? std::stoll(*n) : -1;
  };

  const testing::Case wall = PutWall(**mine);
  // A minute simulated and judged every 0.1 ms, no statics certificate: checks of a minute or
  // more, so that the thread is busy while the test looks.
  const std::string request =
      R"({"optimizations": "none", "threads": 1, )"
      R"("stability": {"simulated_time": 60, "check_interval": 1e-4, "statics_certificate": 0}})";
  const auto publish = [&](char from, char to) {
    std::vector<db::CheckTask> tasks;
    for (char k = from; k < to; ++k)
      tasks.push_back(db::CheckTask{std::string(64, k), wall.mask, "job1", "wall", request, 0});
    return static_cast<bool>((*mine)->PublishTasks(tasks));
  };
  // Told before the worker starts: a notification of these tasks that came after its first
  // claim would be news to it, and a claim in the window below.
  uint64_t seen = 0;
  (void)(*mine)->WaitForNewTasks(&seen, 0);
  ASSERT_TRUE(publish('a', 'f'));
  ASSERT_TRUE((*mine)->WaitForNewTasks(&seen, 5000));

  // Up to 4 kept ahead of one thread, the last 2 left to others: the first claim takes 3 and
  // drains the queue; the thread runs one, two wait, room for two more.
  api::GeometryCache geometry({}, mine->get());
  api::Metrics metrics;
  TaskWorkerOptions options = OneThreadFourAhead();
  options.lease_renew_s = 600;  // no renewal while counting
  options.idle_wait_s = 30;     // nor a claim for want of news
  TaskWorker worker(**mine, geometry, metrics, options);
  worker.Start();
  const std::string me = (*mine)->worker_id();
  ASSERT_TRUE(Eventually([&] {
    return Count(**mine, "running", me) == 3;
  }));
  const int64_t before = updates();
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  EXPECT_EQ(updates(), before) << "claims into the drained queue";
  EXPECT_EQ(Count(**mine, "queued", ""), 2);

  // New tasks: the claim ahead comes at once and takes two (of the queue's five, three left).
  ASSERT_TRUE(publish('f', 'i'));
  EXPECT_TRUE(Eventually([&] {
    return Count(**mine, "running", me) == 5;
  })) << Count(**mine, "running", me);
  EXPECT_EQ(Count(**mine, "queued", ""), 3);
  worker.Stop();
}

}  // namespace
}  // namespace dismantle
