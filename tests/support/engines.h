#pragma once
// Server tests that run on either store: a SQLite file in the server's folder, or a new
// database on the tests' PostgreSQL (tests/support/test_postgres.h). A suite derives from
// EngineTest, calls UseEngine on its servers before starting them, and is instantiated with
// DISMANTLE_ON_EACH_ENGINE(Suite).

#include <string>

#include <gtest/gtest.h>

#include "tests/support/server_process.h"
#include "tests/support/test_postgres.h"

namespace dismantle::testing {

class EngineTest : public ::testing::TestWithParam<std::string> {
 protected:
  bool postgres() const { return GetParam() == "postgresql"; }
  /// On PostgreSQL, points `server` at a new database (it keeps its SQLite file otherwise).
  void UseEngine(ServerProcess& server) {
    if (!postgres()) return;
    Result<std::string> url = CreateTestDatabase();
    ASSERT_TRUE(url) << url.error().ToString();
    server.UseDatabase(*url);
  }
};

inline std::string EngineName(const ::testing::TestParamInfo<std::string>& info) {
  return info.param;
}

}  // namespace dismantle::testing

#define DISMANTLE_ON_EACH_ENGINE(Suite)                                                         \
  INSTANTIATE_TEST_SUITE_P(Engines, Suite,                                                      \
                           ::testing::Values(std::string("sqlite"), std::string("postgresql")), \
                           ::dismantle::testing::EngineName)
