// Heavy requests: at most so many at once, each with a deadline, cancelled when its client
// leaves.

#include "api/heavy_work.h"

#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>

namespace dismantle::api {
namespace {

using namespace std::chrono_literals;

TEST(HeavyWorkTest, AdmitsAtMostTheLimitAndReleases) {
  HeavyWork heavy({2, 60.0});
  auto a = heavy.Begin({});
  auto b = heavy.Begin({});
  ASSERT_TRUE(a);
  ASSERT_TRUE(b);
  EXPECT_FALSE(heavy.Begin({}));
  EXPECT_EQ(heavy.refused(), 1);
  a.reset();
  EXPECT_TRUE(heavy.Begin({}));
}

TEST(HeavyWorkTest, ATicketExpiresAtItsDeadline) {
  HeavyWork heavy({1, 0.2});
  auto t = heavy.Begin({});
  ASSERT_TRUE(t);
  EXPECT_FALSE(t->token().cancelled());
  std::this_thread::sleep_for(300ms);
  EXPECT_TRUE(t->token().cancelled());
  EXPECT_TRUE(t->token().expired());
}

TEST(HeavyWorkTest, AClientThatLeavesCancelsItsTicket) {
  HeavyWork heavy({1, 60.0});
  std::atomic<bool> gone{false};
  auto t = heavy.Begin([&] {
    return gone.load();
  });
  ASSERT_TRUE(t);
  std::this_thread::sleep_for(120ms);
  EXPECT_FALSE(t->token().cancelled());
  gone = true;
  for (int i = 0; i < 40 && !t->token().cancelled(); ++i)
    std::this_thread::sleep_for(10ms);
  EXPECT_TRUE(t->token().cancelled());
  EXPECT_FALSE(t->token().expired());
  EXPECT_EQ(heavy.abandoned(), 1);
}

}  // namespace
}  // namespace dismantle::api
