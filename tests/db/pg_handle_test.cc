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

// The lines of EXPLAIN ANALYZE for `sql` on `conn`.
std::string PlanText(Connection& conn, const std::string& sql) {
  auto plan = conn.Run("EXPLAIN (ANALYZE, FORMAT TEXT) " + sql);
  EXPECT_TRUE(plan) << plan.error().ToString();
  std::string text;
  for (int i = 0; plan && i < plan->size(); ++i)
    text += plan->Text(i, 0) + "\n";
  return text;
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

// A worker's sessions: generic plans, no sequential scans, no JIT compilation.
TEST(PgConnectionTest, OncePlannedSessionsNeitherScanNorCompile) {
  Result<std::string> url = dismantle::testing::CreateTestDatabase();
  ASSERT_TRUE(url) << url.error().ToString();
  auto conn = Connection::Connect(*url, kOncePlannedSessionOptions);
  ASSERT_TRUE(conn) << conn.error().ToString();
  EXPECT_EQ(Setting(*conn, "plan_cache_mode"), "force_generic_plan");
  EXPECT_EQ(Setting(*conn, "enable_seqscan"), "off");
  EXPECT_EQ(Setting(*conn, "jit"), "off");
  // A table without an index can only be scanned: its plan costs more than jit_above_cost.
  ASSERT_TRUE(conn->Run("CREATE TABLE plain (v INTEGER)"));
  const std::string text = PlanText(*conn, "SELECT max(v) FROM plain");
  EXPECT_NE(text.find("Seq Scan"), std::string::npos) << text;
  EXPECT_EQ(text.find("JIT:"), std::string::npos) << text;
  // The same statement on a session without `jit=off` is compiled, where the server can.
  auto other = Connection::Connect(*url, "-c enable_seqscan=off");
  ASSERT_TRUE(other) << other.error().ToString();
  if (Setting(*other, "jit") == "on") {
    auto available = other->Run("SELECT pg_jit_available()");
    ASSERT_TRUE(available) << available.error().ToString();
    if (available->Bool(0, 0)) {
      const std::string with_jit = PlanText(*other, "SELECT max(v) FROM plain");
      EXPECT_NE(with_jit.find("JIT:"), std::string::npos) << with_jit;
    }
  }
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
