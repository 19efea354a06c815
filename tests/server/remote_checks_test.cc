// RemoteChecks on the tests' PostgreSQL, with this test as the worker (the store's task API):
// a check asked for is published and its outcome, carried by the notification, answers it; with
// PublishChildrenOfStable the children of a stable configuration are published before the
// plan asks for them, except remembered ones, and an unstable one publishes none; those a worker
// published with their parent's outcome are not published again.

#include "server/remote_checks.h"

#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "db/store.h"
#include "tests/support/test_postgres.h"

namespace dismantle {
namespace {

// Remembered outcomes: the masks it is given.
class FixedMemory final : public CheckMemory {
 public:
  explicit FixedMemory(std::set<uint64_t> known) : known_(std::move(known)) {}
  std::optional<CheckOutcome> Recall(uint64_t mask) override {
    if (!known_.count(mask)) return std::nullopt;
    return CheckOutcome{Verdict::kStable, false};
  }
  void Remember(uint64_t, const CheckOutcome&) override {}

 private:
  std::set<uint64_t> known_;
};

class RemoteChecksTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Result<std::string> url = testing::CreateTestDatabase();
    ASSERT_TRUE(url) << url.error().ToString();
    url_ = *url;
    auto store = db::Store::Open(url_, db::StoreOptions{});
    ASSERT_TRUE(store) << store.error().ToString();
    store_ = std::move(*store);
  }

  // Plays a worker: claims whatever is queued and ends each task with verdicts_[mask] (unstable
  // when absent) until `stop`, noting what it claimed. With `children`, a stable outcome
  // publishes its children (as TaskWorker does for a graph plan without A, B and C).
  void Work(const std::atomic<bool>& stop, bool children = false) {
    while (!stop) {
      auto claimed = store_->ClaimTasks(8);
      ASSERT_TRUE(claimed) << claimed.error().ToString();
      std::vector<db::TaskOutcome> ends;
      for (const db::CheckTask& t : *claimed) {
        std::lock_guard lock(mu_);
        claimed_.insert(t.mask);
        db::TaskOutcome o;
        o.check_key = t.check_key;
        o.mask = t.mask;
        auto it = verdicts_.find(t.mask);
        o.verdict = it == verdicts_.end() ? Verdict::kUnstable : it->second;
        o.with_children = children && o.verdict == Verdict::kStable;
        ends.push_back(o);
      }
      if (!ends.empty()) {
        ASSERT_TRUE(store_->CompleteTasks(ends));
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  // Claims (as a worker would) until `count` tasks came, for up to 10 s.
  std::vector<db::CheckTask> ClaimAtLeast(size_t count) {
    std::vector<db::CheckTask> claimed;
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (claimed.size() < count && std::chrono::steady_clock::now() < end) {
      auto more = store_->ClaimTasks(8);
      EXPECT_TRUE(more) << more.error().ToString();
      if (!more) break;
      claimed.insert(claimed.end(), more->begin(), more->end());
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return claimed;
  }

  // Asks `remote` for `mask` on a thread of its own (a search thread), the answer in `*out`.
  static std::thread AskOnAThread(RemoteChecks& remote, uint64_t mask,
                                  std::optional<Result<CheckOutcome>>* out) {
    return std::thread([&remote, mask, out] {
      *out = remote.Fn()(mask, CancelToken());
    });
  }

  // The outcome of `mask` that `remote` gives within 5 s (a plan that gives up after that).
  static Result<CheckOutcome> AskWithin5s(RemoteChecks& remote, uint64_t mask) {
    const CancelToken give_up =
        CancelToken().WithDeadline(CancelToken::Clock::now() + std::chrono::seconds(5));
    return remote.Fn()(mask, give_up);
  }

  // The masks of the queued and ended tasks, after the workers had up to 5 s to run them.
  std::set<uint64_t> Claimed(size_t at_least) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    for (;;) {
      {
        std::lock_guard lock(mu_);
        if (claimed_.size() >= at_least || std::chrono::steady_clock::now() > end) return claimed_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }

  std::string url_;
  std::unique_ptr<db::Store> store_;
  std::mutex mu_;
  std::map<uint64_t, Verdict> verdicts_;
  std::set<uint64_t> claimed_;
};

const std::string kKey(64, 'f');

TEST_F(RemoteChecksTest, ChildrenOfAStableCheckArePublishedBeforeTheyAreAsked) {
  verdicts_ = {{0b1111, Verdict::kStable}, {0b1110, Verdict::kStable}};
  std::atomic<bool> stop{false};
  std::thread worker([&] {
    Work(stop);
  });
  {
    RemoteChecks remote(*store_, "job1", "s1", "{}", kKey);
    FixedMemory memory({0b1101});  // remembered: not published
    remote.PublishChildrenOfStable(&memory);
    Result<CheckOutcome> root = remote.Fn()(0b1111, CancelToken());
    ASSERT_TRUE(root) << root.error().ToString();
    EXPECT_EQ(root->verdict, Verdict::kStable);
    // Nobody asked for the children: 1110, 1011 and 0111 ran (1101 is remembered); 1110 was
    // stable, so its children 0110, 1010 and 1100 ran too; 1011 and 0111 were not.
    const std::set<uint64_t> expected = {0b1111, 0b1110, 0b1011, 0b0111, 0b0110, 0b1010, 0b1100};
    EXPECT_EQ(Claimed(expected.size()), expected);
    // Asked for now, a child's outcome is there already.
    Result<CheckOutcome> child = remote.Fn()(0b1011, CancelToken());
    ASSERT_TRUE(child) << child.error().ToString();
    EXPECT_EQ(child->verdict, Verdict::kUnstable);
  }
  stop = true;
  worker.join();
  EXPECT_EQ(Claimed(0).size(), 7u);  // none twice
}

// Statements that published tasks (PublishTasks), counted by a trigger: the children a worker
// publishes with their parent's outcome (CompleteTasks) are not among them.
void CountPublications(const std::string& url) {
  ASSERT_TRUE(testing::PostgresQuery(
      url,
      "CREATE TABLE publications (n bigint); INSERT INTO publications VALUES (0); "
      "CREATE FUNCTION count_publication() RETURNS trigger LANGUAGE plpgsql AS "
      "$$ BEGIN IF current_query() LIKE 'WITH runs AS%' THEN "
      "UPDATE publications SET n = n + 1; END IF; RETURN NULL; END $$; "
      "CREATE TRIGGER counted AFTER INSERT ON tasks FOR EACH STATEMENT "
      "EXECUTE FUNCTION count_publication()"));
}
int64_t Publications(const std::string& url) {
  auto n = testing::PostgresQuery(url, "SELECT n FROM publications");
  return n ? std::stoll(*n) : -1;
}

// The same plan with a worker that publishes the children of stable checks itself: the same
// checks run, once each, and the plan publishes only the root.
TEST_F(RemoteChecksTest, ChildrenTheWorkerPublishedAreNotPublishedAgain) {
  CountPublications(url_);
  verdicts_ = {{0b1111, Verdict::kStable}, {0b1110, Verdict::kStable}};
  // Remembered by the plan and by the database (whose verdicts the worker's statement reads).
  ASSERT_TRUE(store_->PutVerdicts(kKey, {db::StoredVerdict{0b1101, Verdict::kStable, false}}));
  std::atomic<bool> stop{false};
  std::thread worker([&] {
    Work(stop, true);
  });
  {
    RemoteChecks remote(*store_, "job1", "s1", "{}", kKey);
    FixedMemory memory({0b1101});
    remote.PublishChildrenOfStable(&memory);
    Result<CheckOutcome> root = remote.Fn()(0b1111, CancelToken());
    ASSERT_TRUE(root) << root.error().ToString();
    const std::set<uint64_t> expected = {0b1111, 0b1110, 0b1011, 0b0111, 0b0110, 0b1010, 0b1100};
    EXPECT_EQ(Claimed(expected.size()), expected);
    for (uint64_t child : {0b1110, 0b1011, 0b0110}) {
      Result<CheckOutcome> outcome = remote.Fn()(child, CancelToken());
      ASSERT_TRUE(outcome) << outcome.error().ToString();
      EXPECT_EQ(outcome->verdict, child == 0b1110 ? Verdict::kStable : Verdict::kUnstable);
    }
  }
  stop = true;
  worker.join();
  EXPECT_EQ(Claimed(0).size(), 7u);  // none twice
  EXPECT_EQ(Publications(url_), 1);  // the root
}

// A child's outcome that comes before its parent's (another worker ran it first) is kept, and
// answers the child once the parent's outcome makes the plan await it.
TEST_F(RemoteChecksTest, AChildEndedBeforeItsParentIsNotLost) {
  RemoteChecks remote(*store_, "job1", "s1", "{}", kKey);
  FixedMemory memory({});  // the plan remembers nothing
  remote.PublishChildrenOfStable(&memory);
  std::optional<Result<CheckOutcome>> root;
  std::thread asking = AskOnAThread(remote, 0b11, &root);
  // The child 01 was a task already (another plan's); this worker ends it first.
  ASSERT_TRUE(store_->PublishTasks({db::CheckTask{kKey, 0b01, "job0", "s1", "{}", 0}}));
  ASSERT_EQ(ClaimAtLeast(2).size(), 2u);
  ASSERT_TRUE(
      store_->CompleteTasks({db::TaskOutcome{kKey, 0b01, Verdict::kUnstable, true, "", 1}}));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // told before its slot exists
  db::TaskOutcome parent{kKey, 0b11, Verdict::kStable, false, "", 1};
  parent.with_children = true;
  ASSERT_TRUE(store_->CompleteTasks({parent}));
  asking.join();
  ASSERT_TRUE(root && *root) << (root ? root->error().ToString() : "no answer");
  // Gone from the table (a look-up cannot find it): the kept outcome answers, at once.
  ASSERT_TRUE(store_->DeleteTasks("job0"));
  Result<CheckOutcome> child = AskWithin5s(remote, 0b01);
  ASSERT_TRUE(child) << child.error().ToString();
  EXPECT_EQ(child->verdict, Verdict::kUnstable);
  EXPECT_TRUE(child->decided_by_statics);
}

// The database remembers a child that the plan's memory does not (another plan of the same
// geometry found it meanwhile): the worker does not publish it, and its outcome, told with its
// parent's, answers the plan without a task.
TEST_F(RemoteChecksTest, AChildTheDatabaseRemembersIsToldWithItsParent) {
  ASSERT_TRUE(store_->PutVerdicts(kKey, {db::StoredVerdict{0b01, Verdict::kUnstable, true}}));
  RemoteChecks remote(*store_, "job1", "s1", "{}", kKey);
  FixedMemory memory({});  // the plan remembers nothing
  remote.PublishChildrenOfStable(&memory);
  std::optional<Result<CheckOutcome>> root;
  std::thread asking = AskOnAThread(remote, 0b11, &root);
  ASSERT_EQ(ClaimAtLeast(1).size(), 1u);
  db::TaskOutcome parent{kKey, 0b11, Verdict::kStable, false, "", 1};
  parent.with_children = true;
  ASSERT_TRUE(store_->CompleteTasks({parent}));
  asking.join();
  ASSERT_TRUE(root && *root) << (root ? root->error().ToString() : "no answer");
  // No worker runs here: only the notification can answer (a republished task would wait).
  Result<CheckOutcome> child = AskWithin5s(remote, 0b01);
  ASSERT_TRUE(child) << child.error().ToString();
  EXPECT_EQ(child->verdict, Verdict::kUnstable);
  EXPECT_TRUE(child->decided_by_statics);
  auto queued = store_->ClaimTasks(8);  // the new child only
  ASSERT_TRUE(queued) << queued.error().ToString();
  ASSERT_EQ(queued->size(), 1u);
  EXPECT_EQ((*queued)[0].mask, 0b10u);
}

TEST_F(RemoteChecksTest, WithoutChildrenOnlyWhatIsAskedIsPublished) {
  verdicts_ = {{0b111, Verdict::kStable}};
  std::atomic<bool> stop{false};
  std::thread worker([&] {
    Work(stop);
  });
  {
    RemoteChecks remote(*store_, "job1", "s1", "{}", kKey);
    Result<CheckOutcome> root = remote.Fn()(0b111, CancelToken());
    ASSERT_TRUE(root) << root.error().ToString();
    EXPECT_EQ(root->verdict, Verdict::kStable);
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  stop = true;
  worker.join();
  EXPECT_EQ(Claimed(0), std::set<uint64_t>{0b111});
}

}  // namespace
}  // namespace dismantle
