#pragma once
// The tests' PostgreSQL: ctest starts one server for the whole run (the fixture
// `postgres_server`, scripts/pg-test-server.sh) and names its state folder in
// DISMANTLE_TEST_PG_DIR; each test makes a database of its own there.

#include <string>

#include "core/common/error.h"

namespace dismantle::testing {

/// The maintenance URL of the tests' server (DISMANTLE_TEST_PG_DIR/url). Errors: kUnavailable
/// when the variable is unset (the test binary was not started by ctest) or the file is
/// missing (the fixture did not start the server); the message says which.
Result<std::string> TestPostgresUrl();

/// Creates a new, empty database on the tests' server and returns its URL.
Result<std::string> CreateTestDatabase();

/// Drops a database CreateTestDatabase made (its connections are ended first). Errors:
/// kInvalidArgument for another URL, kUnavailable, kInternal.
Result<void> DropTestDatabase(const std::string& database_url);

/// The first column of the first row of `sql` on the database at `url` ("" if no row).
/// Errors: kUnavailable, kInternal.
Result<std::string> PostgresQuery(const std::string& url, const std::string& sql);

}  // namespace dismantle::testing
