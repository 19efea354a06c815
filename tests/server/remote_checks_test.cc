// RemoteChecks on the tests' PostgreSQL, with this test as the worker (the store's task API):
// a check asked for is published and its outcome, carried by the notification, answers it; with
// PublishChildrenOfStable the children of a stable configuration are published before the
// plan asks for them, except remembered ones, and an unstable one publishes none.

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
  // when absent) until `stop`, noting what it claimed.
  void Work(const std::atomic<bool>& stop) {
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
        ends.push_back(o);
      }
      if (!ends.empty()) {
        ASSERT_TRUE(store_->CompleteTasks(ends));
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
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
