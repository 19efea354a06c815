#include "db/task_notice.h"

#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace dismantle::db {
namespace {

TaskOutcome Outcome(const std::string& key, uint64_t mask, Verdict verdict, bool statics,
                    const std::string& error = "") {
  TaskOutcome o;
  o.check_key = key;
  o.mask = mask;
  o.verdict = verdict;
  o.decided_by_statics = statics;
  o.error = error;
  return o;
}

// A batch of outcomes under two keys is one payload and decodes to the same verdicts; a failed
// check is not carried and asks for a look-up of its key only.
TEST(TaskNotice, RoundTripByKey) {
  const std::vector<TaskOutcome> batch = {Outcome("k1", 7, Verdict::kStable, false),
                                          Outcome("k1", 1ull << 63, Verdict::kUnstable, true),
                                          Outcome("k2", 3, Verdict::kUndecided, false),
                                          Outcome("k2", 5, Verdict::kStable, false, "boom")};
  const std::vector<std::string> payloads = EncodeTaskNotices(batch);
  ASSERT_EQ(payloads.size(), 1u);
  EXPECT_EQ(payloads[0], "k1:7.00,-9223372036854775808.11;k2:3.20,5.e");
  const TaskNotice notice = DecodeTaskNotice(payloads[0]);
  ASSERT_EQ(notice.outcomes.size(), 2u);
  const std::vector<TaskOutcome>& k1 = notice.outcomes.at("k1");
  ASSERT_EQ(k1.size(), 2u);
  EXPECT_EQ(k1[0].mask, 7u);
  EXPECT_EQ(k1[0].verdict, Verdict::kStable);
  EXPECT_FALSE(k1[0].decided_by_statics);
  EXPECT_EQ(k1[1].mask, 1ull << 63);
  EXPECT_EQ(k1[1].verdict, Verdict::kUnstable);
  EXPECT_TRUE(k1[1].decided_by_statics);
  EXPECT_EQ(k1[1].check_key, "k1");
  const std::vector<TaskOutcome>& k2 = notice.outcomes.at("k2");
  ASSERT_EQ(k2.size(), 1u);
  EXPECT_EQ(k2[0].verdict, Verdict::kUndecided);
  EXPECT_EQ(notice.look_up, std::vector<std::string>{"k2"});
}

// A stable outcome whose children went out with it says so ("c"); an unstable one never does,
// and an older payload without the mark decodes as before.
TEST(TaskNotice, ChildrenPublishedWithAStableOne) {
  std::vector<TaskOutcome> batch = {Outcome("k", 7, Verdict::kStable, false),
                                    Outcome("k", 6, Verdict::kUnstable, true),
                                    Outcome("k", 5, Verdict::kStable, true)};
  batch[0].with_children = batch[1].with_children = true;
  const std::vector<std::string> payloads = EncodeTaskNotices(batch);
  ASSERT_EQ(payloads.size(), 1u);
  EXPECT_EQ(payloads[0], "k:7.00c,6.11,5.01");
  const TaskNotice notice = DecodeTaskNotice(payloads[0]);
  const std::vector<TaskOutcome>& k = notice.outcomes.at("k");
  ASSERT_EQ(k.size(), 3u);
  EXPECT_TRUE(k[0].with_children);
  EXPECT_FALSE(k[1].with_children);
  EXPECT_FALSE(k[2].with_children);
  EXPECT_EQ(k[2].verdict, Verdict::kStable);
  const TaskNotice odd = DecodeTaskNotice("k:6.11c");  // a mark on an unstable one means nothing
  ASSERT_EQ(odd.outcomes.at("k").size(), 1u);
  EXPECT_FALSE(odd.outcomes.at("k")[0].with_children);
  EXPECT_EQ(DecodeTaskNotice("k:7.00x").look_up, std::vector<std::string>{""});  // malformed
}

// A large batch is split into payloads NOTIFY accepts, and together they carry every outcome.
TEST(TaskNotice, LargeBatchIsSplit) {
  const std::string key(64, 'a');
  std::vector<TaskOutcome> batch;
  for (uint64_t m = 0; m < 2000; ++m)
    batch.push_back(Outcome(key, m * 1000003, Verdict::kStable, m % 2 == 0));
  const std::vector<std::string> payloads = EncodeTaskNotices(batch, 1000);
  ASSERT_GT(payloads.size(), 20u);
  size_t carried = 0;
  for (const std::string& p : payloads) {
    EXPECT_LE(p.size(), 1000u);
    const TaskNotice notice = DecodeTaskNotice(p);
    EXPECT_TRUE(notice.look_up.empty());
    for (const TaskOutcome& o : notice.outcomes.at(key)) {
      EXPECT_EQ(o.mask, batch[carried].mask);
      EXPECT_EQ(o.decided_by_statics, batch[carried].decided_by_statics);
      ++carried;
    }
  }
  EXPECT_EQ(carried, batch.size());
  EXPECT_TRUE(EncodeTaskNotices({}).empty());
}

// An empty payload (a task published) or one this version cannot read asks every plan to look.
TEST(TaskNotice, EmptyOrMalformedAsksForLookUp) {
  for (const char* payload :
       {"", "k1", ":7.00", "k1:7", "k1:x.00", "k1:7.9", "k1:7.02", "k1:7.0"}) {
    const TaskNotice notice = DecodeTaskNotice(payload);
    EXPECT_TRUE(notice.outcomes.empty()) << payload;
    EXPECT_EQ(notice.look_up, std::vector<std::string>{""}) << payload;
  }
}

}  // namespace
}  // namespace dismantle::db
