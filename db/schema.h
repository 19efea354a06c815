#pragma once
// The schema as a list of migrations keyed on PRAGMA user_version. Internal to db/.

#include <sqlite3.h>

#include "core/common/error.h"

namespace dismantle::db {

/// The user_version after every migration (the number of migrations).
int LatestSchemaVersion();

/// Applies the migrations above the database's user_version, each in its own BEGIN IMMEDIATE
/// transaction that also sets user_version. Returns the version reached.
/// Errors: kFailedPrecondition if the database is newer than this binary; SQLite errors.
Result<int> Migrate(sqlite3* db);

}  // namespace dismantle::db
