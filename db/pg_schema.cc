#include "db/pg_schema.h"

#include <array>
#include <string>

namespace dismantle::db::pg {
namespace {

// Migration N (1-based) takes schema_version from N-1 to N. Never edit a released migration:
// append a new one. The tables mirror the SQLite schema (db/schema.cc, at its version 4) with
// PostgreSQL's types; `seq` columns give the insertion order that SQLite's rowid gives. A running
// job belongs to a lease: `lease_owner` (a process's worker id) until `lease_until_ms`.
constexpr const char* kMigration1 = R"sql(
CREATE TABLE meshes (
  id TEXT PRIMARY KEY,
  format TEXT NOT NULL CHECK (format IN ('obj', 'stl')),
  triangles BIGINT NOT NULL,
  volume DOUBLE PRECISION NOT NULL,
  watertight BOOLEAN NOT NULL,
  created_at_ms BIGINT NOT NULL,
  data BYTEA NOT NULL
);

CREATE TABLE scenes (
  id TEXT PRIMARY KEY,
  name TEXT NOT NULL,
  bodies INTEGER NOT NULL,
  created_at_ms BIGINT NOT NULL,
  json TEXT NOT NULL
);
CREATE INDEX scenes_by_time ON scenes (created_at_ms, id);

CREATE TABLE scene_meshes (
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  mesh_id TEXT NOT NULL REFERENCES meshes (id),
  PRIMARY KEY (scene_id, mesh_id)
);
CREATE INDEX scene_meshes_by_mesh ON scene_meshes (mesh_id);

CREATE TABLE demonstrations (
  seq BIGSERIAL,
  id TEXT PRIMARY KEY,
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  created_at_ms BIGINT NOT NULL,
  body_order BYTEA NOT NULL
);
CREATE INDEX demonstrations_by_scene ON demonstrations (scene_id, created_at_ms, seq);

CREATE TABLE jobs (
  seq BIGSERIAL,
  id TEXT PRIMARY KEY,
  kind TEXT NOT NULL,
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  graph_id TEXT,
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
  cancel_requested BOOLEAN NOT NULL DEFAULT false,
  created_at_ms BIGINT NOT NULL,
  started_at_ms BIGINT NOT NULL DEFAULT 0,
  finished_at_ms BIGINT NOT NULL DEFAULT 0,
  owner TEXT NOT NULL DEFAULT '',
  lease_owner TEXT NOT NULL DEFAULT '',
  lease_until_ms BIGINT NOT NULL DEFAULT 0
);
CREATE INDEX jobs_by_time ON jobs (created_at_ms, id);
CREATE INDEX jobs_by_scene ON jobs (scene_id, created_at_ms, id);
CREATE INDEX jobs_by_state ON jobs (state, created_at_ms, seq);
CREATE INDEX jobs_by_owner ON jobs (owner, state);

CREATE TABLE graphs (
  id TEXT PRIMARY KEY,
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  job_id TEXT REFERENCES jobs (id) ON DELETE SET NULL,
  root BIGINT NOT NULL,
  node_count BIGINT NOT NULL,
  created_at_ms BIGINT NOT NULL,
  summary_json TEXT NOT NULL,
  nodes BYTEA NOT NULL CHECK (length(nodes) = 9 * node_count)
);
CREATE INDEX graphs_by_scene ON graphs (scene_id);
CREATE INDEX graphs_by_job ON graphs (job_id);
ALTER TABLE jobs ADD CONSTRAINT jobs_graph_fk
  FOREIGN KEY (graph_id) REFERENCES graphs (id) ON DELETE SET NULL;
CREATE INDEX jobs_by_graph ON jobs (graph_id);

CREATE TABLE scene_geometry (
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  options_key TEXT NOT NULL,
  format BIGINT NOT NULL,
  created_at_ms BIGINT NOT NULL,
  data BYTEA NOT NULL,
  PRIMARY KEY (scene_id, options_key)
);

CREATE TABLE verdicts (
  check_key TEXT NOT NULL,
  mask BIGINT NOT NULL,
  verdict SMALLINT NOT NULL CHECK (verdict IN (0, 1)),
  statics BOOLEAN NOT NULL,
  created_at_ms BIGINT NOT NULL,
  PRIMARY KEY (check_key, mask)
);
)sql";

// One plan's stability checks spread over every worker: a task per (check key, mask), claimed
// under a lease like a job, and each worker's totals (/metrics).
constexpr const char* kMigration2 = R"sql(
CREATE TABLE tasks (
  check_key TEXT NOT NULL,
  mask BIGINT NOT NULL,
  seq BIGSERIAL,
  job_id TEXT NOT NULL,
  scene_id TEXT NOT NULL,
  request_json TEXT NOT NULL,
  state TEXT NOT NULL DEFAULT 'queued' CHECK (state IN ('queued', 'running', 'done', 'failed')),
  worker TEXT NOT NULL DEFAULT '',
  lease_until_ms BIGINT NOT NULL DEFAULT 0,
  attempts INTEGER NOT NULL DEFAULT 0,
  verdict SMALLINT NOT NULL DEFAULT 2,
  statics BOOLEAN NOT NULL DEFAULT false,
  error TEXT NOT NULL DEFAULT '',
  created_at_ms BIGINT NOT NULL,
  PRIMARY KEY (check_key, mask)
);
CREATE INDEX tasks_queue ON tasks (state, seq);
CREATE INDEX tasks_by_job ON tasks (job_id);
CREATE TABLE workers (
  id TEXT PRIMARY KEY,
  tasks_done BIGINT NOT NULL DEFAULT 0,
  check_ms BIGINT NOT NULL DEFAULT 0,
  last_seen_ms BIGINT NOT NULL
);
)sql";

// Tasks are a work queue that each plan publishes again while it waits (every 2 s), and their
// verdicts are kept in `verdicts`: they need no write-ahead log. An unlogged table is emptied by
// a crash of the database and costs no WAL per claim and end. A claim finds the oldest queued
// task and the expired leases through partial indexes, whatever the number of ended tasks.
constexpr const char* kMigration3 = R"sql(
ALTER TABLE tasks SET UNLOGGED;
DROP INDEX tasks_queue;
CREATE INDEX tasks_ready ON tasks (seq) WHERE state = 'queued';
CREATE INDEX tasks_leased ON tasks (lease_until_ms) WHERE state = 'running';
)sql";

// Which scenes have the geometry of which check key: verdicts go with the last scene that names
// their key. The verdicts kept before are a cache nobody names: they go.
constexpr const char* kMigration4 = R"sql(
CREATE TABLE scene_checks (
  scene_id TEXT NOT NULL REFERENCES scenes (id) ON DELETE CASCADE,
  check_key TEXT NOT NULL,
  PRIMARY KEY (scene_id, check_key)
);
CREATE INDEX scene_checks_by_key ON scene_checks (check_key);
DELETE FROM verdicts;
)sql";

// Plans share the queue by turns: a plan's tasks are numbered on from its last turn or from the
// queue's head, whichever is later, and claims go by turn (then by publication). A plan that
// comes while another one's long level is queued has its tasks claimed between that level's.
constexpr const char* kMigration5 = R"sql(
ALTER TABLE tasks ADD COLUMN turn BIGINT NOT NULL DEFAULT 0;
DROP INDEX tasks_ready;
CREATE INDEX tasks_ready ON tasks (turn, seq) WHERE state = 'queued';
DROP INDEX tasks_by_job;
CREATE INDEX tasks_by_job ON tasks (job_id, turn);
)sql";

constexpr std::array<const char*, 5> kMigrations = {kMigration1, kMigration2, kMigration3,
                                                    kMigration4, kMigration5};

// Any 64-bit number the project owns: the advisory lock that serialises migrations.
constexpr const char* kMigrationLock = "SELECT pg_advisory_xact_lock(7420190001)";

}  // namespace

int LatestSchemaVersion() {
  return static_cast<int>(kMigrations.size());
}

Result<int> Migrate(Connection& conn) {
  if (auto r = conn.ExecScript("BEGIN"); !r) return tl::unexpected(r.error());
  auto body = [&]() -> Result<int> {
    if (auto r = conn.Run(kMigrationLock); !r) return tl::unexpected(r.error());
    if (auto r =
            conn.ExecScript("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)");
        !r) {
      return tl::unexpected(r.error());
    }
    auto rows = conn.Run("SELECT max(version) FROM schema_version");
    if (!rows) return tl::unexpected(rows.error());
    int version = rows->IsNull(0, 0) ? 0 : rows->Int(0, 0);
    if (version > LatestSchemaVersion()) {
      return Fail(ErrorCode::kFailedPrecondition,
                  "database schema version " + std::to_string(version) +
                      " is newer than this binary's " + std::to_string(LatestSchemaVersion()));
    }
    while (version < LatestSchemaVersion()) {
      const int next = version + 1;
      if (auto r = conn.ExecScript(kMigrations[next - 1]); !r) {
        return Fail(r.error().code,
                    "migration " + std::to_string(next) + " failed: " + r.error().message);
      }
      version = next;
    }
    if (auto r = conn.Run("DELETE FROM schema_version"); !r) return tl::unexpected(r.error());
    if (auto r = conn.Run("INSERT INTO schema_version (version) VALUES ($1)", version); !r) {
      return tl::unexpected(r.error());
    }
    return version;
  };
  Result<int> version = body();
  if (version) {
    if (auto r = conn.ExecScript("COMMIT"); !r) return tl::unexpected(r.error());
  } else {
    (void)conn.ExecScript("ROLLBACK");
  }
  return version;
}

}  // namespace dismantle::db::pg
