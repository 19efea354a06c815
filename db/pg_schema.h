#pragma once
// The PostgreSQL schema and its migrations. Internal to db/.

#include "core/common/error.h"
#include "db/pg_handle.h"

namespace dismantle::db::pg {

/// The schema version this binary writes.
int LatestSchemaVersion();

/// Applies the pending migrations in one transaction under an advisory lock (servers and
/// workers that start together migrate once) and returns the version. Errors: those of the
/// database; kFailedPrecondition if the schema is newer than this binary.
Result<int> Migrate(Connection& conn);

}  // namespace dismantle::db::pg
