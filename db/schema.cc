#include "db/schema.h"

#include <array>
#include <string>

#include "db/sqlite_handle.h"

namespace dismantle::db {
namespace {

// Migration N (1-based) takes user_version from N-1 to N. Never edit a released migration:
// append a new one (ALTER TABLE, new index, data fix) to kMigrations.
//
// STRICT tables reject values of the wrong type. Listings page on (created_at_ms, id) newest
// first; the queue is read oldest first by (state, created_at_ms, rowid). Graph nodes are a
// BLOB of 9 bytes per node, kept as the last column so that reading a summary never touches
// the blob's overflow pages. jobs.graph_id and graphs.job_id point at each other; both are
// ON DELETE SET NULL so that deleting a scene cascades in one statement.
constexpr const char* kMigration1 = R"sql(
CREATE TABLE meshes (
  id TEXT PRIMARY KEY,
  format TEXT NOT NULL CHECK (format IN ('obj', 'stl')),
  triangles INTEGER NOT NULL,
  volume REAL NOT NULL,
  watertight INTEGER NOT NULL CHECK (watertight IN (0, 1)),
  created_at_ms INTEGER NOT NULL,
  data BLOB NOT NULL
) STRICT;

CREATE TABLE scenes (
  id TEXT PRIMARY KEY,
  name TEXT NOT NULL,
  bodies INTEGER NOT NULL,
  created_at_ms INTEGER NOT NULL,
  json TEXT NOT NULL
) STRICT;
CREATE INDEX scenes_by_time ON scenes (created_at_ms, id);

CREATE TABLE demonstrations (
  id TEXT PRIMARY KEY,
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  created_at_ms INTEGER NOT NULL,
  body_order BLOB NOT NULL
) STRICT;
CREATE INDEX demonstrations_by_scene ON demonstrations (scene_id, created_at_ms);

CREATE TABLE graphs (
  id TEXT PRIMARY KEY,
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  job_id TEXT REFERENCES jobs (id) ON DELETE SET NULL,
  root INTEGER NOT NULL,
  node_count INTEGER NOT NULL,
  created_at_ms INTEGER NOT NULL,
  summary_json TEXT NOT NULL,
  nodes BLOB NOT NULL CHECK (length(nodes) = 9 * node_count)
) STRICT;
CREATE INDEX graphs_by_scene ON graphs (scene_id);
CREATE INDEX graphs_by_job ON graphs (job_id);

CREATE TABLE jobs (
  id TEXT PRIMARY KEY,
  kind TEXT NOT NULL,
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  graph_id TEXT REFERENCES graphs (id) ON DELETE SET NULL,
  state TEXT NOT NULL CHECK (state IN
    ('queued', 'running', 'succeeded', 'failed', 'cancelled', 'truncated')),
  request_json TEXT NOT NULL,
  progress_json TEXT NOT NULL DEFAULT '',
  summary_json TEXT NOT NULL DEFAULT '',
  result_json TEXT NOT NULL DEFAULT '',
  error_json TEXT NOT NULL DEFAULT '',
  idempotency_key TEXT UNIQUE,
  request_hash TEXT NOT NULL DEFAULT '',
  attempts INTEGER NOT NULL DEFAULT 0,
  cancel_requested INTEGER NOT NULL DEFAULT 0 CHECK (cancel_requested IN (0, 1)),
  created_at_ms INTEGER NOT NULL,
  started_at_ms INTEGER NOT NULL DEFAULT 0,
  finished_at_ms INTEGER NOT NULL DEFAULT 0
) STRICT;
CREATE INDEX jobs_by_time ON jobs (created_at_ms, id);
CREATE INDEX jobs_by_scene ON jobs (scene_id, created_at_ms, id);
CREATE INDEX jobs_by_state ON jobs (state, created_at_ms);
CREATE INDEX jobs_by_graph ON jobs (graph_id);
)sql";

// Prepared contact geometry of a scene (api/geometry_cache), one row per set of geometry
// options. Only a cache: a row may be dropped or replaced at any time, and a blob whose format
// the binary does not read is rebuilt. It goes with its scene.
constexpr const char* kMigration2 = R"sql(
CREATE TABLE scene_geometry (
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  options_key TEXT NOT NULL,
  format INTEGER NOT NULL,
  created_at_ms INTEGER NOT NULL,
  data BLOB NOT NULL,
  PRIMARY KEY (scene_id, options_key)
) STRICT;
)sql";

// Which meshes each scene names (a mesh a scene names cannot be deleted; one that no scene
// names any more goes with its last scene), filled for the scenes stored before from their
// documents, and who queued each job (quotas and fair claiming are per owner).
constexpr const char* kMigration3 = R"sql(
CREATE TABLE scene_meshes (
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  mesh_id TEXT NOT NULL REFERENCES meshes (id),
  PRIMARY KEY (scene_id, mesh_id)
) STRICT;
CREATE INDEX scene_meshes_by_mesh ON scene_meshes (mesh_id);
INSERT INTO scene_meshes (scene_id, mesh_id)
  SELECT s.id, m.id FROM scenes s JOIN meshes m ON instr(s.json, '"' || m.id || '"') > 0;
ALTER TABLE jobs ADD COLUMN owner TEXT NOT NULL DEFAULT '';
CREATE INDEX jobs_by_owner ON jobs (owner, state);
)sql";

// Remembered stability checks (api/verdict_memory): the verdict of each configuration, by the
// key of what decides a check (scene geometry, geometry and stability options). Not tied to a
// scene row: the same scene uploaded again, or planned with other optimizations or goals,
// finds its verdicts.
constexpr const char* kMigration4 = R"sql(
CREATE TABLE verdicts (
  check_key TEXT NOT NULL,
  mask INTEGER NOT NULL,
  verdict INTEGER NOT NULL CHECK (verdict IN (0, 1)),
  statics INTEGER NOT NULL CHECK (statics IN (0, 1)),
  created_at_ms INTEGER NOT NULL,
  PRIMARY KEY (check_key, mask)
) STRICT, WITHOUT ROWID;
)sql";

// Which scenes have the geometry of which check key: verdicts go with the last scene that names
// their key. The verdicts kept before are a cache nobody names: they go.
constexpr const char* kMigration5 = R"sql(
CREATE TABLE scene_checks (
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  check_key TEXT NOT NULL,
  PRIMARY KEY (scene_id, check_key)
) STRICT;
CREATE INDEX scene_checks_by_key ON scene_checks (check_key);
DELETE FROM verdicts;
)sql";

constexpr std::array<const char*, 5> kMigrations = {kMigration1, kMigration2, kMigration3,
                                                    kMigration4, kMigration5};

Result<int> UserVersion(sqlite3* db) {
  Result<Statement> stmt = Statement::Prepare(db, "PRAGMA user_version");
  if (!stmt) return tl::unexpected(stmt.error());
  Result<bool> row = stmt->Step();
  if (!row) return tl::unexpected(row.error());
  if (!*row) return Fail(ErrorCode::kInternal, "PRAGMA user_version returned no row");
  return stmt->Int(0);
}

}  // namespace

int LatestSchemaVersion() {
  return static_cast<int>(kMigrations.size());
}

Result<int> Migrate(sqlite3* db) {
  Result<int> version = UserVersion(db);
  if (!version) return version;
  if (*version > LatestSchemaVersion()) {
    return Fail(ErrorCode::kFailedPrecondition,
                "database schema version " + std::to_string(*version) +
                    " is newer than this binary's " + std::to_string(LatestSchemaVersion()));
  }
  // The caller holds the store's exclusive lock, so no other connection migrates meanwhile.
  while (*version < LatestSchemaVersion()) {
    const int next = *version + 1;
    if (Result<void> r = Exec(db, "BEGIN IMMEDIATE"); !r) return tl::unexpected(r.error());
    Result<void> step = Exec(db, kMigrations[next - 1]);
    // user_version cannot be a bound parameter; `next` is our own integer.
    const std::string set_version = "PRAGMA user_version = " + std::to_string(next);
    if (step) step = Exec(db, set_version.c_str());
    if (step) step = Exec(db, "COMMIT");
    if (!step) {
      (void)Exec(db, "ROLLBACK");
      return Fail(step.error().code,
                  "migration " + std::to_string(next) + " failed: " + step.error().message);
    }
    version = next;
  }
  return version;
}

}  // namespace dismantle::db
