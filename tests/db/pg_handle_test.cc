// A PostgreSQL connection's session options (db/pg_handle.h), on the tests' server.

#include "db/pg_handle.h"

#include <gtest/gtest.h>

#include "tests/support/test_postgres.h"

namespace dismantle::db::pg {
namespace {

std::string Setting(Connection& conn, const std::string& name) {
  auto rows = conn.Run("SELECT current_setting($1)", name);
  EXPECT_TRUE(rows) << rows.error().ToString();
  return rows && rows->size() == 1 ? rows->Text(0, 0) : "";
}

// Options given to Connect hold for the session, and again after a reconnection.
TEST(PgConnectionTest, ServerOptionsHoldAcrossAReset) {
  Result<std::string> url = dismantle::testing::CreateTestDatabase();
  ASSERT_TRUE(url) << url.error().ToString();
  auto conn = Connection::Connect(*url, "-c plan_cache_mode=force_generic_plan");
  ASSERT_TRUE(conn) << conn.error().ToString();
  EXPECT_EQ(Setting(*conn, "plan_cache_mode"), "force_generic_plan");
  ASSERT_TRUE(conn->Reset());
  EXPECT_EQ(Setting(*conn, "plan_cache_mode"), "force_generic_plan");
  auto plain = Connection::Connect(*url);
  ASSERT_TRUE(plain) << plain.error().ToString();
  EXPECT_EQ(Setting(*plain, "plan_cache_mode"), "auto");
}

// The URL's own `options` replace them: the operator has the last word.
TEST(PgConnectionTest, TheUrlsOptionsWin) {
  Result<std::string> url = dismantle::testing::CreateTestDatabase();
  ASSERT_TRUE(url) << url.error().ToString();
  const std::string custom = *url + (url->find('?') == std::string::npos ? "?" : "&") +
                             "options=-c%20plan_cache_mode%3Dforce_custom_plan";
  auto conn = Connection::Connect(custom, "-c plan_cache_mode=force_generic_plan");
  ASSERT_TRUE(conn) << conn.error().ToString();
  EXPECT_EQ(Setting(*conn, "plan_cache_mode"), "force_custom_plan");
}

}  // namespace
}  // namespace dismantle::db::pg
