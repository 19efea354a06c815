#include "db/store.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <sqlite3.h>

#include "db/pg_handle.h"
#include "tests/db/store_test_util.h"
#include "tests/db/temp_dir.h"
#include "tests/support/test_postgres.h"

namespace dismantle::db {
namespace {

using testing::MakeJob;
using testing::MakeScene;
using testing::TempDir;

// Reads one value of `sql` through a separate raw connection (what an operator would see).
std::string RawQuery(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  std::string out;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) == SQLITE_OK) {
    sqlite3_stmt* stmt = nullptr;
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt, nullptr) == SQLITE_OK &&
        sqlite3_step(stmt) == SQLITE_ROW) {
      const unsigned char* text = sqlite3_column_text(stmt, 0);
      if (text != nullptr) out = reinterpret_cast<const char*>(text);
    }
    sqlite3_finalize(stmt);
  }
  sqlite3_close(db);
  return out;
}

// The store under test on one engine: "sqlite" (a file in a temporary folder) or "postgresql"
// (a new database on the tests' server).
class StoreFixture : public ::testing::Test {
 protected:
  void SetUpOn(const std::string& engine) {
    engine_ = engine;
    if (engine_ == "postgresql") {
      Result<std::string> url = dismantle::testing::CreateTestDatabase();
      ASSERT_TRUE(url) << url.error().ToString();
      location_ = *url;
    } else {
      location_ = path();
    }
    Open();
  }
  void SetUp() override { SetUpOn("sqlite"); }
  bool postgres() const { return engine_ == "postgresql"; }

  void Open() {
    Result<std::unique_ptr<Store>> store = Store::Open(location_, Options());
    ASSERT_TRUE(store) << store.error().ToString();
    dut_ = std::move(*store);
  }

  // One value of `sql` read past the store (what an operator would see).
  std::string Raw(const std::string& sql) {
    if (!postgres()) return RawQuery(path(), sql);
    Result<std::string> out = dismantle::testing::PostgresQuery(location_, sql);
    EXPECT_TRUE(out) << out.error().ToString();
    return out ? *out : std::string();
  }

  StoreOptions Options() {
    StoreOptions options;
    options.max_attempts = 2;
    options.now_ms = [this] {
      return clock_.load();
    };
    return options;
  }

  // Closes the store (as a crash or restart would) and opens it again. On PostgreSQL the
  // process that died held leases: they run out before anyone recovers its jobs.
  void Reopen() {
    dut_.reset();
    if (postgres()) clock_ += Options().lease_ms + 1;
    Open();
  }

  std::string path() const { return dir_.File("data/dismantle.db"); }

  // Puts a scene and returns its id.
  std::string AddScene(const std::string& id, int64_t created_at_ms = 0) {
    Result<bool> put = dut_->PutScene(MakeScene(id, created_at_ms));
    EXPECT_TRUE(put) << put.error().ToString();
    return id;
  }

  // Enqueues a job and claims it; returns the running job.
  JobRecord StartJob(const std::string& scene_id) {
    Result<JobRecord> job = dut_->EnqueueJob(MakeJob(scene_id));
    EXPECT_TRUE(job) << job.error().ToString();
    Result<std::optional<JobRecord>> claimed = dut_->ClaimNextJob();
    EXPECT_TRUE(claimed && claimed->has_value());
    EXPECT_EQ((*claimed)->id, job->id);
    return **claimed;
  }

  TempDir dir_;
  std::atomic<int64_t> clock_{1'700'000'000'000};
  std::string engine_;
  std::string location_;
  std::unique_ptr<Store> dut_;
};

// The shared store suite: every test of StoreTest runs on SQLite and on PostgreSQL.
class StoreTest : public StoreFixture, public ::testing::WithParamInterface<std::string> {
 protected:
  void SetUp() override { SetUpOn(GetParam()); }
};
INSTANTIATE_TEST_SUITE_P(Engines, StoreTest, ::testing::Values("sqlite", "postgresql"),
                         [](const ::testing::TestParamInfo<std::string>& engine) {
                           return engine.param;
                         });

// What only the SQLite store has: its file, pragmas, lock file and older schemas.
using SqliteStoreTest = StoreFixture;

// Open creates the folder, enables WAL and applies migrations 1 to 3 (scene_geometry,
// scene_meshes and job owners); reopening keeps the version.
TEST_F(SqliteStoreTest, OpenAppliesSchemaAndWal) {
  EXPECT_EQ(dut_->schema_version(), 5);
  EXPECT_EQ(RawQuery(path(), "PRAGMA journal_mode"), "wal");
  EXPECT_EQ(RawQuery(path(), "PRAGMA user_version"), "5");
  Reopen();
  EXPECT_EQ(dut_->schema_version(), 5);
  DB_ASSERT_OK_AND_ASSIGN(check, dut_->IntegrityCheck());
  EXPECT_EQ(check, "ok");
  DB_ASSERT_OK_AND_ASSIGN(checkpointed, dut_->CheckpointWal());
  EXPECT_TRUE(checkpointed);
}

// A database of schema 1 (before scene_geometry) keeps its scenes and gains the table.
// Turns the database back into schema 2 (no scene_meshes, no jobs.owner, no verdicts or
// scene_checks), or 1 (no scene_geometry either), as an older binary left it.
void Downgrade(const std::string& path, int version) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  std::string sql =
      "DROP TABLE scene_checks; DROP TABLE verdicts; DROP TABLE scene_meshes; "
      "DROP INDEX jobs_by_owner; "
      "ALTER TABLE jobs DROP COLUMN owner;";
  if (version == 1) sql += "DROP TABLE scene_geometry;";
  sql += "PRAGMA user_version = " + std::to_string(version);
  char* error = nullptr;
  EXPECT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error), SQLITE_OK)
      << (error ? error : "");
  sqlite3_free(error);
  sqlite3_close(db);
}

TEST_F(SqliteStoreTest, SchemaOneMigratesToTheLatest) {
  DB_ASSERT_OK(dut_->PutScene(MakeScene("s1")));
  dut_.reset();
  Downgrade(path(), 1);
  Reopen();
  EXPECT_EQ(dut_->schema_version(), 5);
  DB_ASSERT_OK(dut_->GetScene("s1"));
  DB_ASSERT_OK_AND_ASSIGN(put, dut_->PutSceneGeometry("s1", "k", StoredGeometry{1, "bytes"}));
  EXPECT_TRUE(put);
}

// Migration 3 finds which stored scenes name which meshes from their documents, so a mesh an
// older scene names cannot be deleted, and it goes with that scene.
TEST_F(SqliteStoreTest, SchemaTwoLearnsWhichScenesNameWhichMeshes) {
  const std::string mesh_id(64, 'a');
  DB_ASSERT_OK(dut_->PutMesh(MeshRecord{mesh_id, "obj", "v 0 0 0\n", 0, 0.0, false, 0}));
  SceneRecord scene = MakeScene("s1");
  scene.json = R"({"bodies":[{"shape":{"type":"mesh","mesh":")" + mesh_id + R"("}}]})";
  DB_ASSERT_OK(dut_->PutScene(scene));
  dut_.reset();
  Downgrade(path(), 2);
  Reopen();
  EXPECT_EQ(dut_->schema_version(), 5);
  EXPECT_EQ(RawQuery(path(), "SELECT count(*) FROM scene_meshes WHERE scene_id = 's1'"), "1");
  EXPECT_EQ(dut_->DeleteMesh(mesh_id).error().code, ErrorCode::kFailedPrecondition);
  DB_ASSERT_OK(dut_->DeleteScene("s1"));
  EXPECT_EQ(dut_->GetMesh(mesh_id).error().code, ErrorCode::kNotFound);
}

// Scene geometry rows: absent until put, replaced by a second put, refused for a missing
// scene, and deleted with their scene.
TEST_P(StoreTest, SceneGeometryRows) {
  DB_ASSERT_OK(dut_->PutScene(MakeScene("s1")));
  DB_ASSERT_OK_AND_ASSIGN(none, dut_->GetSceneGeometry("s1", "k"));
  EXPECT_FALSE(none.has_value());
  DB_ASSERT_OK(dut_->PutSceneGeometry("s1", "k", StoredGeometry{1, std::string("a\0b", 3)}));
  DB_ASSERT_OK(dut_->PutSceneGeometry("s1", "k", StoredGeometry{2, "second"}));
  DB_ASSERT_OK(dut_->PutSceneGeometry("s1", "other", StoredGeometry{1, "other"}));
  DB_ASSERT_OK_AND_ASSIGN(row, dut_->GetSceneGeometry("s1", "k"));
  ASSERT_TRUE(row.has_value());
  EXPECT_EQ(row->format, 2);
  EXPECT_EQ(row->data, "second");
  DB_ASSERT_OK_AND_ASSIGN(missing, dut_->PutSceneGeometry("nope", "k", StoredGeometry{1, "x"}));
  EXPECT_FALSE(missing);
  DB_ASSERT_OK(dut_->DeleteScene("s1"));
  DB_ASSERT_OK_AND_ASSIGN(gone, dut_->GetSceneGeometry("s1", "other"));
  EXPECT_FALSE(gone.has_value());
}

// A database from a newer binary is refused rather than misread.
TEST_F(SqliteStoreTest, NewerSchemaIsRefused) {
  dut_.reset();
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path().c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "PRAGMA user_version = 99", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
  Result<std::unique_ptr<Store>> store = Store::Open(path(), Options());
  ASSERT_FALSE(store);
  EXPECT_EQ(store.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(store.error().message.find("99"), std::string::npos);
}

// Bad options and paths are kInvalidArgument.
TEST_F(SqliteStoreTest, BadOptions) {
  StoreOptions options;
  options.reader_connections = 0;
  EXPECT_EQ(Store::Open(dir_.File("x.db"), options).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(Store::Open(":memory:").error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(Store::Open("").error().code, ErrorCode::kInvalidArgument);
}

// A second Store on the same file in this process fails while the first lives, then works.
TEST_F(SqliteStoreTest, SecondOpenInProcessFails) {
  Result<std::unique_ptr<Store>> second = Store::Open(path(), Options());
  ASSERT_FALSE(second);
  EXPECT_EQ(second.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(second.error().message.find(path() + ".lock"), std::string::npos)
      << second.error().message;
  dut_.reset();
  Result<std::unique_ptr<Store>> third = Store::Open(path(), Options());
  EXPECT_TRUE(third) << third.error().ToString();
}

// Meshes are content-addressed: the same id again keeps the first record.
TEST_P(StoreTest, MeshRoundTrip) {
  MeshRecord mesh;
  mesh.data = std::string("solid \0\x01\xff binary", 17);
  mesh.id = Sha256Hex(mesh.data);
  mesh.format = "stl";
  mesh.triangles = 12;
  mesh.volume = 0.125;
  mesh.watertight = true;
  mesh.created_at_ms = 42;
  DB_ASSERT_OK_AND_ASSIGN(fresh, dut_->PutMesh(mesh));
  EXPECT_TRUE(fresh);
  MeshRecord again = mesh;
  again.triangles = 99;
  DB_ASSERT_OK_AND_ASSIGN(fresh_again, dut_->PutMesh(again));
  EXPECT_FALSE(fresh_again);
  DB_ASSERT_OK_AND_ASSIGN(got, dut_->GetMesh(mesh.id));
  EXPECT_EQ(got.id, mesh.id);
  EXPECT_EQ(got.format, "stl");
  EXPECT_EQ(got.data, mesh.data);
  EXPECT_EQ(got.triangles, 12);
  EXPECT_DOUBLE_EQ(got.volume, 0.125);
  EXPECT_TRUE(got.watertight);
  EXPECT_EQ(got.created_at_ms, 42);
  EXPECT_EQ(dut_->GetMesh("nope").error().code, ErrorCode::kNotFound);
  // A format the schema does not know is refused by its CHECK constraint.
  MeshRecord bad = mesh;
  bad.id = "other";
  bad.format = "ply";
  EXPECT_FALSE(dut_->PutMesh(bad));
}

// Scenes come back as stored; an id cannot be reused; a missing one is kNotFound.
TEST_P(StoreTest, SceneRoundTrip) {
  const SceneRecord scene = MakeScene("s1", 1234);
  DB_ASSERT_OK(dut_->PutScene(scene));
  DB_ASSERT_OK_AND_ASSIGN(got, dut_->GetScene("s1"));
  EXPECT_EQ(got.id, "s1");
  EXPECT_EQ(got.name, scene.name);
  EXPECT_EQ(got.bodies, 3);
  EXPECT_EQ(got.json, scene.json);
  EXPECT_EQ(got.created_at_ms, 1234);
  EXPECT_EQ(dut_->PutScene(scene).error().code, ErrorCode::kAlreadyExists);
  EXPECT_EQ(dut_->GetScene("s2").error().code, ErrorCode::kNotFound);
  // created_at_ms 0 is "now" from the injected clock.
  DB_ASSERT_OK(dut_->PutScene(MakeScene("s2")));
  EXPECT_EQ(dut_->GetScene("s2")->created_at_ms, clock_.load());
}

// Demonstrations keep their order and come back oldest first.
TEST_P(StoreTest, DemonstrationRoundTrip) {
  AddScene("s1");
  DB_ASSERT_OK(dut_->PutDemonstration({"d2", "s1", {2, 1, 0}, 20}));
  DB_ASSERT_OK(dut_->PutDemonstration({"d1", "s1", {0, 1, 2}, 10}));
  DB_ASSERT_OK(dut_->PutDemonstration({"d3", "s1", {}, 20}));
  DB_ASSERT_OK_AND_ASSIGN(demos, dut_->ListDemonstrations("s1"));
  ASSERT_EQ(demos.size(), 3u);
  EXPECT_EQ(demos[0].id, "d1");
  EXPECT_EQ(demos[0].order, (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(demos[1].id, "d2");
  EXPECT_EQ(demos[1].order, (std::vector<int>{2, 1, 0}));
  EXPECT_EQ(demos[2].id, "d3");
  EXPECT_TRUE(demos[2].order.empty());
  EXPECT_EQ(demos[0].scene_id, "s1");
  EXPECT_EQ(demos[0].created_at_ms, 10);
  EXPECT_EQ(dut_->PutDemonstration({"d4", "nope", {0}, 0}).error().code, ErrorCode::kNotFound);
  EXPECT_EQ(dut_->ListDemonstrations("nope").error().code, ErrorCode::kNotFound);
}

// Every field of a job survives the store; the store sets state and counters itself.
TEST_P(StoreTest, JobRoundTrip) {
  AddScene("s1");
  JobRecord job = MakeJob("s1", 555, "j1");
  job.kind = "plan";
  job.idempotency_key = "key-1";
  job.state = JobState::kSucceeded;  // ignored: a new job is queued
  job.attempts = 7;                  // ignored
  DB_ASSERT_OK_AND_ASSIGN(queued, dut_->EnqueueJob(job));
  EXPECT_EQ(queued.id, "j1");
  EXPECT_EQ(queued.state, JobState::kQueued);
  EXPECT_EQ(queued.attempts, 0);
  DB_ASSERT_OK_AND_ASSIGN(got, dut_->GetJob("j1"));
  EXPECT_EQ(got.id, "j1");
  EXPECT_EQ(got.kind, "plan");
  EXPECT_EQ(got.scene_id, "s1");
  EXPECT_EQ(got.graph_id, "");
  EXPECT_EQ(got.state, JobState::kQueued);
  EXPECT_EQ(got.request_json, job.request_json);
  EXPECT_EQ(got.request_hash, job.request_hash);
  EXPECT_EQ(got.idempotency_key, "key-1");
  EXPECT_EQ(got.progress_json, "");
  EXPECT_EQ(got.summary_json, "");
  EXPECT_EQ(got.attempts, 0);
  EXPECT_EQ(got.created_at_ms, 555);
  EXPECT_EQ(got.started_at_ms, 0);
  EXPECT_EQ(got.finished_at_ms, 0);
  EXPECT_FALSE(got.cancel_requested);
  EXPECT_EQ(dut_->GetJob("nope").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(dut_->EnqueueJob(MakeJob("nope")).error().code, ErrorCode::kNotFound);
  EXPECT_EQ(dut_->EnqueueJob(MakeJob("s1", 0, "j1")).error().code, ErrorCode::kAlreadyExists);
  // An empty id gets a fresh one.
  DB_ASSERT_OK_AND_ASSIGN(generated, dut_->EnqueueJob(MakeJob("s1")));
  EXPECT_EQ(generated.id.size(), 32u);
  EXPECT_EQ(generated.created_at_ms, clock_.load());
}

// Scenes page newest first in three pages; an insert between pages neither repeats nor skips
// an item; items carry no document.
TEST_P(StoreTest, ListScenesPaging) {
  std::vector<std::string> expected;
  for (int i = 0; i < 8; ++i) {
    // Two scenes share each timestamp, so the id breaks ties.
    const std::string id = "scene-" + std::to_string(i);
    AddScene(id, 1000 + i / 2);
  }
  DB_ASSERT_OK_AND_ASSIGN(page1, dut_->ListScenes(3, ""));
  ASSERT_EQ(page1.items.size(), 3u);
  ASSERT_FALSE(page1.next_page_token.empty());
  AddScene("newest", 5000);
  AddScene("also-old", 1000);  // older than the first page's last item: appears later
  DB_ASSERT_OK_AND_ASSIGN(page2, dut_->ListScenes(3, page1.next_page_token));
  ASSERT_EQ(page2.items.size(), 3u);
  DB_ASSERT_OK_AND_ASSIGN(page3, dut_->ListScenes(3, page2.next_page_token));
  ASSERT_EQ(page3.items.size(), 3u);
  EXPECT_TRUE(page3.next_page_token.empty());  // a full last page has no token

  std::vector<std::string> seen;
  for (const auto* page : {&page1, &page2, &page3}) {
    for (const SceneRecord& scene : page->items) {
      seen.push_back(scene.id);
      EXPECT_TRUE(scene.json.empty());
      EXPECT_EQ(scene.bodies, 3);
    }
  }
  const std::vector<std::string> want = {"scene-7", "scene-6", "scene-5", "scene-4", "scene-3",
                                         "scene-2", "scene-1", "scene-0", "also-old"};
  EXPECT_EQ(seen, want);

  EXPECT_EQ(dut_->ListScenes(3, "not-a-token").error().code, ErrorCode::kInvalidArgument);
  DB_ASSERT_OK_AND_ASSIGN(jobs, dut_->ListJobs("", 1, ""));
  EXPECT_TRUE(jobs.items.empty());
  DB_ASSERT_OK_AND_ASSIGN(all, dut_->ListScenes(10, ""));
  EXPECT_EQ(all.items.size(), 10u);
  EXPECT_TRUE(all.next_page_token.empty());
  DB_ASSERT_OK_AND_ASSIGN(defaults, dut_->ListScenes(0, ""));
  EXPECT_EQ(defaults.items.size(), 10u);
}

// Jobs page newest first, over all scenes or one; tokens are per listing.
TEST_P(StoreTest, ListJobsPaging) {
  AddScene("a");
  AddScene("b");
  for (int i = 0; i < 7; ++i) {
    DB_ASSERT_OK(
        dut_->EnqueueJob(MakeJob(i % 2 == 0 ? "a" : "b", 100 + i, "j" + std::to_string(i))));
  }
  std::vector<std::string> seen;
  std::string token;
  int pages = 0;
  do {
    DB_ASSERT_OK_AND_ASSIGN(page, dut_->ListJobs("a", 2, token));
    for (const JobRecord& job : page.items)
      seen.push_back(job.id);
    token = page.next_page_token;
    ++pages;
  } while (!token.empty() && pages < 10);
  EXPECT_EQ(seen, (std::vector<std::string>{"j6", "j4", "j2", "j0"}));
  EXPECT_EQ(pages, 2);

  DB_ASSERT_OK_AND_ASSIGN(first, dut_->ListJobs("", 3, ""));
  ASSERT_EQ(first.items.size(), 3u);
  EXPECT_EQ(first.items[0].id, "j6");
  EXPECT_EQ(first.items[0].request_json, MakeJob("a").request_json);
  DB_ASSERT_OK_AND_ASSIGN(second, dut_->ListJobs("", 3, first.next_page_token));
  EXPECT_EQ(second.items[0].id, "j3");
  // A jobs token is not a scenes token.
  EXPECT_EQ(dut_->ListScenes(3, first.next_page_token).error().code, ErrorCode::kInvalidArgument);
}

// The same idempotency key returns the first job and inserts nothing.
TEST_P(StoreTest, IdempotencyKey) {
  AddScene("s1");
  JobRecord job = MakeJob("s1");
  job.idempotency_key = "client-key";
  DB_ASSERT_OK_AND_ASSIGN(first, dut_->EnqueueJob(job));
  JobRecord retry = MakeJob("s1");
  retry.idempotency_key = "client-key";
  retry.request_hash = "different";
  DB_ASSERT_OK_AND_ASSIGN(second, dut_->EnqueueJob(retry, /*max_live=*/1));
  EXPECT_EQ(second.id, first.id);
  EXPECT_EQ(second.request_hash, job.request_hash);  // the caller sees the mismatch
  DB_ASSERT_OK_AND_ASSIGN(counts, dut_->CountLiveJobs());
  EXPECT_EQ(counts.first, 1);
  // Jobs without a key never collide (NULL is not unique-constrained).
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1")));
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1")));
  EXPECT_EQ(dut_->CountLiveJobs()->first, 3);
}

// Past max_live queued or running jobs, EnqueueJob is kResourceExhausted; a final job frees room.
TEST_P(StoreTest, LiveLimit) {
  AddScene("s1");
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1"), 2));
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1"), 2));
  Result<JobRecord> third = dut_->EnqueueJob(MakeJob("s1"), 2);
  ASSERT_FALSE(third);
  EXPECT_EQ(third.error().code, ErrorCode::kResourceExhausted);
  DB_ASSERT_OK_AND_ASSIGN(claimed, dut_->ClaimNextJob());
  ASSERT_TRUE(claimed);
  EXPECT_EQ(dut_->EnqueueJob(MakeJob("s1"), 2).error().code, ErrorCode::kResourceExhausted);
  DB_ASSERT_OK(dut_->FinishJob(claimed->id, JobState::kSucceeded, "{}", "", "", std::nullopt));
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1"), 2));
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1"), 0));  // 0 = no limit
  DB_ASSERT_OK_AND_ASSIGN(counts, dut_->CountLiveJobs());
  EXPECT_EQ(counts, (std::pair<int64_t, int64_t>(3, 0)));
}

// Claims take the oldest queued job first, count the attempt and stamp the start.
TEST_P(StoreTest, ClaimOrder) {
  AddScene("s1");
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1", 300, "late")));
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1", 100, "early")));
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1", 200, "middle")));
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1", 200, "middle-2")));  // same time: insertion order
  std::vector<std::string> order;
  for (;;) {
    DB_ASSERT_OK_AND_ASSIGN(job, dut_->ClaimNextJob());
    if (!job) break;
    EXPECT_EQ(job->state, JobState::kRunning);
    EXPECT_EQ(job->attempts, 1);
    EXPECT_EQ(job->started_at_ms, clock_.load());
    order.push_back(job->id);
  }
  EXPECT_EQ(order, (std::vector<std::string>{"early", "middle", "middle-2", "late"}));
  EXPECT_EQ(dut_->CountLiveJobs().value(), (std::pair<int64_t, int64_t>(0, 4)));
}

// Cancelling a queued job ends it at once; a running one only gets the flag; a final one is
// unchanged.
TEST_P(StoreTest, CancelQueuedAndRunning) {
  AddScene("s1");
  const JobRecord running = StartJob("s1");
  DB_ASSERT_OK_AND_ASSIGN(queued, dut_->EnqueueJob(MakeJob("s1")));
  clock_ += 10;
  DB_ASSERT_OK_AND_ASSIGN(cancelled, dut_->RequestCancel(queued.id));
  EXPECT_EQ(cancelled.state, JobState::kCancelled);
  EXPECT_TRUE(cancelled.cancel_requested);
  EXPECT_EQ(cancelled.finished_at_ms, clock_.load());
  DB_ASSERT_OK_AND_ASSIGN(none, dut_->ClaimNextJob());
  EXPECT_FALSE(none);  // a cancelled job is never claimed

  DB_ASSERT_OK_AND_ASSIGN(flagged, dut_->RequestCancel(running.id));
  EXPECT_EQ(flagged.state, JobState::kRunning);
  EXPECT_TRUE(flagged.cancel_requested);
  EXPECT_EQ(flagged.finished_at_ms, 0);
  EXPECT_TRUE(dut_->IsCancelRequested(running.id).value());
  DB_ASSERT_OK(dut_->FinishJob(running.id, JobState::kCancelled, "{}", "", "", std::nullopt));
  DB_ASSERT_OK_AND_ASSIGN(final_job, dut_->RequestCancel(running.id));
  EXPECT_EQ(final_job.state, JobState::kCancelled);

  DB_ASSERT_OK_AND_ASSIGN(done, dut_->EnqueueJob(MakeJob("s1")));
  DB_ASSERT_OK(dut_->ClaimNextJob());
  DB_ASSERT_OK(dut_->FinishJob(done.id, JobState::kSucceeded, "{}", "", "", std::nullopt));
  DB_ASSERT_OK_AND_ASSIGN(unchanged, dut_->RequestCancel(done.id));
  EXPECT_EQ(unchanged.state, JobState::kSucceeded);
  EXPECT_FALSE(unchanged.cancel_requested);
  EXPECT_EQ(dut_->RequestCancel("nope").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(dut_->IsCancelRequested("nope").error().code, ErrorCode::kNotFound);
}

// A finished plan stores its graph in the same transaction: 100k nodes round-trip at 9 bytes
// per node, and the summary reads without the nodes.
TEST_P(StoreTest, FinishWithLargeGraph) {
  AddScene("s1");
  const JobRecord job = StartJob("s1");
  GraphRecord graph;
  graph.id = "g1";
  graph.root = ~uint64_t{0};
  graph.summary_json = R"({"nodes":100000})";
  for (uint64_t i = 0; i < 100000; ++i) {
    graph.nodes.push_back({i * 0x9e3779b97f4a7c15ull, static_cast<Decision>(i % 4)});
  }
  DB_ASSERT_OK(dut_->UpdateJobProgress(job.id, R"({"nodes":99999})"));
  DB_ASSERT_OK(
      dut_->FinishJob(job.id, JobState::kSucceeded, R"({"stable":100000})", "", "", graph));

  DB_ASSERT_OK_AND_ASSIGN(finished, dut_->GetJob(job.id));
  EXPECT_EQ(finished.state, JobState::kSucceeded);
  EXPECT_EQ(finished.graph_id, "g1");
  EXPECT_EQ(finished.summary_json, R"({"stable":100000})");
  EXPECT_EQ(finished.progress_json, R"({"nodes":99999})");
  EXPECT_EQ(finished.finished_at_ms, clock_.load());

  DB_ASSERT_OK_AND_ASSIGN(got, dut_->GetGraph("g1"));
  EXPECT_EQ(got.scene_id, "s1");
  EXPECT_EQ(got.job_id, job.id);
  EXPECT_EQ(got.root, ~uint64_t{0});
  EXPECT_EQ(got.summary_json, graph.summary_json);
  EXPECT_EQ(got.node_count, 100000);
  ASSERT_EQ(got.nodes.size(), graph.nodes.size());
  for (size_t i = 0; i < graph.nodes.size(); ++i) {
    ASSERT_EQ(got.nodes[i].mask, graph.nodes[i].mask) << i;
    ASSERT_EQ(got.nodes[i].decided_by, graph.nodes[i].decided_by) << i;
  }
  EXPECT_EQ(Raw("SELECT length(nodes) FROM graphs WHERE id = 'g1'"), "900000");

  DB_ASSERT_OK_AND_ASSIGN(summary, dut_->GetGraphSummary("g1"));
  EXPECT_TRUE(summary.nodes.empty());
  EXPECT_EQ(summary.node_count, 100000);
  EXPECT_EQ(summary.summary_json, graph.summary_json);
  EXPECT_EQ(dut_->GetGraph("nope").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(dut_->GetGraphSummary("nope").error().code, ErrorCode::kNotFound);
}

// FinishJob checks its contract, and a failed graph insert leaves the job running (one
// transaction).
TEST_P(StoreTest, FinishJobContract) {
  AddScene("s1");
  DB_ASSERT_OK_AND_ASSIGN(queued, dut_->EnqueueJob(MakeJob("s1", 1)));
  EXPECT_EQ(dut_->FinishJob(queued.id, JobState::kSucceeded, "", "", "", std::nullopt).error().code,
            ErrorCode::kFailedPrecondition);
  EXPECT_EQ(dut_->FinishJob("nope", JobState::kFailed, "", "", "", std::nullopt).error().code,
            ErrorCode::kNotFound);
  DB_ASSERT_OK_AND_ASSIGN(claimed, dut_->ClaimNextJob());
  ASSERT_TRUE(claimed);
  const JobRecord job = *claimed;
  EXPECT_EQ(dut_->FinishJob(job.id, JobState::kRunning, "", "", "", std::nullopt).error().code,
            ErrorCode::kInvalidArgument);

  GraphRecord graph;
  graph.id = "g1";
  graph.nodes = {{1, Decision::kSimulated}};
  DB_ASSERT_OK(dut_->FinishJob(job.id, JobState::kTruncated, "{}", "", "", graph));
  const JobRecord other = StartJob("s1");  // the queue is empty again
  Result<bool> clash = dut_->FinishJob(other.id, JobState::kSucceeded, R"({"x":1})", "", "", graph);
  ASSERT_FALSE(clash);
  EXPECT_EQ(clash.error().code, ErrorCode::kAlreadyExists);
  DB_ASSERT_OK_AND_ASSIGN(still, dut_->GetJob(other.id));
  EXPECT_EQ(still.state, JobState::kRunning);
  EXPECT_EQ(still.summary_json, "");
  // Without an id the graph gets one; the error document of a failure is kept.
  graph.id = "";
  DB_ASSERT_OK(dut_->FinishJob(other.id, JobState::kFailed, "", "", R"({"title":"x"})", graph));
  DB_ASSERT_OK_AND_ASSIGN(failed, dut_->GetJob(other.id));
  EXPECT_EQ(failed.error_json, R"({"title":"x"})");
  EXPECT_EQ(failed.graph_id.size(), 32u);
  EXPECT_EQ(dut_->GetGraph(failed.graph_id)->job_id, other.id);
}

// A motion job names its input graph; an unknown graph is kNotFound; finishing keeps it.
TEST_P(StoreTest, MotionJobKeepsItsGraph) {
  AddScene("s1");
  const JobRecord plan = StartJob("s1");
  GraphRecord graph;
  graph.id = "g1";
  DB_ASSERT_OK(dut_->FinishJob(plan.id, JobState::kSucceeded, "{}", "", "", graph));
  JobRecord motion = MakeJob("s1");
  motion.kind = "motion";
  motion.graph_id = "nope";
  EXPECT_EQ(dut_->EnqueueJob(motion).error().code, ErrorCode::kNotFound);
  motion.graph_id = "g1";
  DB_ASSERT_OK_AND_ASSIGN(queued, dut_->EnqueueJob(motion));
  DB_ASSERT_OK(dut_->ClaimNextJob());
  DB_ASSERT_OK(
      dut_->FinishJob(queued.id, JobState::kSucceeded, "{}", R"({"steps":[]})", "", std::nullopt));
  DB_ASSERT_OK_AND_ASSIGN(done, dut_->GetJob(queued.id));
  EXPECT_EQ(done.kind, "motion");
  EXPECT_EQ(done.graph_id, "g1");
  EXPECT_EQ(done.result_json, R"({"steps":[]})");
}

// Progress is stored only for running jobs.
TEST_P(StoreTest, Progress) {
  AddScene("s1");
  DB_ASSERT_OK_AND_ASSIGN(queued, dut_->EnqueueJob(MakeJob("s1", 5)));
  DB_ASSERT_OK_AND_ASSIGN(stored_queued, dut_->UpdateJobProgress(queued.id, "{}"));
  EXPECT_FALSE(stored_queued);
  DB_ASSERT_OK(dut_->ClaimNextJob());
  DB_ASSERT_OK_AND_ASSIGN(stored, dut_->UpdateJobProgress(queued.id, R"({"level":2})"));
  EXPECT_TRUE(stored);
  EXPECT_EQ(dut_->GetJob(queued.id)->progress_json, R"({"level":2})");
  EXPECT_EQ(dut_->UpdateJobProgress("nope", "{}").error().code, ErrorCode::kNotFound);
  // The durable path still works after the NORMAL one.
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1")));
}

// A graceful shutdown puts running jobs back and gives their attempt back (a requeue is no
// crash: it must not spend the crash budget), or ends cancelled ones.
TEST_P(StoreTest, Requeue) {
  AddScene("s1");
  const JobRecord job = StartJob("s1");
  EXPECT_EQ(job.attempts, 1);
  DB_ASSERT_OK_AND_ASSIGN(requeued, dut_->RequeueJob(job.id));
  EXPECT_TRUE(requeued);
  DB_ASSERT_OK_AND_ASSIGN(back, dut_->GetJob(job.id));
  EXPECT_EQ(back.state, JobState::kQueued);
  EXPECT_EQ(back.attempts, 0);
  EXPECT_EQ(dut_->RequeueJob(job.id).error().code, ErrorCode::kFailedPrecondition);
  // Requeued as often as the budget allows and more, it still runs.
  for (int i = 0; i < 3; ++i) {
    DB_ASSERT_OK_AND_ASSIGN(claimed, dut_->ClaimNextJob());
    ASSERT_TRUE(claimed.has_value());
    EXPECT_EQ(claimed->attempts, 1);
    DB_ASSERT_OK(dut_->RequeueJob(job.id));
  }
  DB_ASSERT_OK_AND_ASSIGN(again, dut_->ClaimNextJob());
  EXPECT_EQ((*again).attempts, 1);
  DB_ASSERT_OK(dut_->RequestCancel(job.id));
  DB_ASSERT_OK_AND_ASSIGN(requeued_cancelled, dut_->RequeueJob(job.id));
  EXPECT_FALSE(requeued_cancelled);
  EXPECT_EQ(dut_->GetJob(job.id)->state, JobState::kCancelled);
  EXPECT_EQ(dut_->RequeueJob("nope").error().code, ErrorCode::kNotFound);
}

// After a crash, running jobs are requeued until they used max_attempts (2 here), then failed
// with the given problem document; queued and final jobs are untouched.
TEST_P(StoreTest, Recovery) {
  AddScene("s1");
  const JobRecord job = StartJob("s1");
  DB_ASSERT_OK_AND_ASSIGN(waiting, dut_->EnqueueJob(MakeJob("s1")));
  const std::string lost = R"({"title":"worker lost"})";

  Reopen();  // the "crash": nothing told the store the job stopped
  DB_ASSERT_OK_AND_ASSIGN(first, dut_->RecoverJobs(lost));
  EXPECT_EQ(first.requeued, 1);
  EXPECT_EQ(first.failed, 0);
  DB_ASSERT_OK_AND_ASSIGN(requeued, dut_->GetJob(job.id));
  EXPECT_EQ(requeued.state, JobState::kQueued);
  EXPECT_EQ(requeued.attempts, 1);
  EXPECT_EQ(dut_->GetJob(waiting.id)->state, JobState::kQueued);

  DB_ASSERT_OK_AND_ASSIGN(second_run, dut_->ClaimNextJob());
  ASSERT_TRUE(second_run);
  EXPECT_EQ(second_run->id, job.id);  // it kept its place at the head of the queue
  EXPECT_EQ(second_run->attempts, 2);
  Reopen();
  DB_ASSERT_OK_AND_ASSIGN(second, dut_->RecoverJobs(lost));
  EXPECT_EQ(second.requeued, 0);
  EXPECT_EQ(second.failed, 1);
  DB_ASSERT_OK_AND_ASSIGN(failed, dut_->GetJob(job.id));
  EXPECT_EQ(failed.state, JobState::kFailed);
  EXPECT_EQ(failed.error_json, lost);
  EXPECT_EQ(failed.finished_at_ms, clock_.load());

  // A running job whose cancel was requested is not run again.
  DB_ASSERT_OK_AND_ASSIGN(third_run, dut_->ClaimNextJob());
  ASSERT_TRUE(third_run);
  EXPECT_EQ(third_run->id, waiting.id);
  DB_ASSERT_OK(dut_->RequestCancel(waiting.id));
  Reopen();
  DB_ASSERT_OK_AND_ASSIGN(third, dut_->RecoverJobs(lost));
  EXPECT_EQ(third.cancelled, 1);
  EXPECT_EQ(dut_->GetJob(waiting.id)->state, JobState::kCancelled);
  DB_ASSERT_OK_AND_ASSIGN(nothing, dut_->RecoverJobs(lost));
  EXPECT_EQ(nothing.requeued + nothing.failed + nothing.cancelled, 0);
}

// Deleting a scene removes its demonstrations, jobs and graphs, and is refused while one of its
// jobs is live.
TEST_P(StoreTest, DeleteSceneCascade) {
  AddScene("s1");
  AddScene("s2");
  DB_ASSERT_OK(dut_->PutDemonstration({"d1", "s1", {0, 1}, 0}));
  const JobRecord plan = StartJob("s1");
  GraphRecord graph;
  graph.id = "g1";
  graph.nodes = {{3, Decision::kSimulated}};
  DB_ASSERT_OK(dut_->FinishJob(plan.id, JobState::kSucceeded, "{}", "", "", graph));
  DB_ASSERT_OK_AND_ASSIGN(live, dut_->EnqueueJob(MakeJob("s1")));
  DB_ASSERT_OK_AND_ASSIGN(other, dut_->EnqueueJob(MakeJob("s2")));

  Result<bool> refused = dut_->DeleteScene("s1");
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_TRUE(dut_->GetScene("s1"));
  DB_ASSERT_OK(dut_->RequestCancel(live.id));

  DB_ASSERT_OK(dut_->DeleteScene("s1"));
  EXPECT_EQ(dut_->GetScene("s1").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(dut_->GetJob(plan.id).error().code, ErrorCode::kNotFound);
  EXPECT_EQ(dut_->GetJob(live.id).error().code, ErrorCode::kNotFound);
  EXPECT_EQ(dut_->GetGraph("g1").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(dut_->ListDemonstrations("s1").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(Raw("SELECT count(*) FROM demonstrations"), "0");
  EXPECT_TRUE(dut_->GetJob(other.id));
  EXPECT_EQ(dut_->DeleteScene("s1").error().code, ErrorCode::kNotFound);
  EXPECT_EQ(dut_->IntegrityCheck().value(), "ok");
  if (!postgres()) {
    EXPECT_EQ(Raw("SELECT count(*) FROM pragma_foreign_key_check"), "0");
  }
}

// Verdicts are remembered by check key: the first verdict of a mask stays, undecided checks
// are not kept, and other keys see nothing. They do not belong to a scene row.
TEST_P(StoreTest, VerdictsByCheckKey) {
  DB_ASSERT_OK_AND_ASSIGN(none, dut_->GetVerdicts("k1"));
  EXPECT_TRUE(none.empty());
  const uint64_t high = uint64_t{1} << 63 | 5;  // every bit of a mask survives
  DB_ASSERT_OK(dut_->PutVerdicts("k1", {{3, Verdict::kStable, false},
                                        {high, Verdict::kUnstable, true},
                                        {7, Verdict::kUndecided, false}}));
  DB_ASSERT_OK(dut_->PutVerdicts("k1", {{3, Verdict::kUnstable, true}}));
  DB_ASSERT_OK(dut_->PutVerdicts("k2", {{3, Verdict::kUnstable, false}}));
  DB_ASSERT_OK(dut_->PutVerdicts("k1", {}));
  DB_ASSERT_OK_AND_ASSIGN(got, dut_->GetVerdicts("k1"));
  ASSERT_EQ(got.size(), 2u);
  std::sort(got.begin(), got.end(), [](const StoredVerdict& a, const StoredVerdict& b) {
    return a.mask < b.mask;
  });
  EXPECT_EQ(got[0].mask, 3u);
  EXPECT_EQ(got[0].verdict, Verdict::kStable);
  EXPECT_FALSE(got[0].decided_by_statics);
  EXPECT_EQ(got[1].mask, high);
  EXPECT_EQ(got[1].verdict, Verdict::kUnstable);
  EXPECT_TRUE(got[1].decided_by_statics);
  Reopen();
  EXPECT_EQ(dut_->GetVerdicts("k1")->size(), 2u);
  EXPECT_EQ(dut_->GetVerdicts("k2")->size(), 1u);
}

// Verdicts stay while a scene names their key and go with the last one; another key's stay.
TEST_P(StoreTest, VerdictsGoWithTheLastSceneOfTheirKey) {
  AddScene("s1");
  AddScene("s2");
  EXPECT_EQ(dut_->NameCheckKey("none", "k1").error().code, ErrorCode::kNotFound);
  DB_ASSERT_OK(dut_->NameCheckKey("s1", "k1"));
  DB_ASSERT_OK(dut_->NameCheckKey("s1", "k1"));  // again: nothing changes
  DB_ASSERT_OK(dut_->NameCheckKey("s2", "k1"));
  DB_ASSERT_OK(dut_->NameCheckKey("s2", "k2"));
  DB_ASSERT_OK(dut_->PutVerdicts("k1", {{3, Verdict::kStable, false}}));
  DB_ASSERT_OK(dut_->PutVerdicts("k2", {{5, Verdict::kUnstable, false}}));
  DB_ASSERT_OK(dut_->DeleteScene("s1"));
  EXPECT_EQ(dut_->GetVerdicts("k1")->size(), 1u);  // s2 still names it
  DB_ASSERT_OK(dut_->DeleteScene("s2"));
  EXPECT_EQ(dut_->GetVerdicts("k1")->size(), 0u);
  EXPECT_EQ(dut_->GetVerdicts("k2")->size(), 0u);
  EXPECT_EQ(Raw("SELECT count(*) FROM scene_checks"), "0");
}

// Readiness and the engine's name.
TEST_P(StoreTest, PingAndEngine) {
  DB_ASSERT_OK(dut_->Ping());
  EXPECT_EQ(std::string(dut_->engine()), GetParam());
  EXPECT_EQ(dut_->shared(), postgres());
}

// What only the PostgreSQL store has: several processes on one database, leases, notifications.
class PostgresStoreTest : public StoreFixture {
 protected:
  void SetUp() override { SetUpOn("postgresql"); }

  // Publishes tasks 1 to `count` of `key` (of plan job1 on scene s1).
  void PublishMasks(const std::string& key, uint64_t count) {
    std::vector<CheckTask> tasks;
    for (uint64_t m = 1; m <= count; ++m)
      tasks.push_back(CheckTask{key, m, "job1", "s1", "{}", 0});
    DB_ASSERT_OK(dut_->PublishTasks(tasks));
  }

  // The outcomes `store` was told for `subscription`, once `count` came or after 5 s.
  static std::vector<TaskOutcome> Told(Store& store, uint64_t subscription, size_t count) {
    std::vector<TaskOutcome> told;
    uint64_t seen = 0;
    const auto start = std::chrono::steady_clock::now();
    while (told.size() < count &&
           std::chrono::steady_clock::now() - start < std::chrono::seconds(5)) {
      store.WaitForTaskChange(&seen, 100);
      Store::NotifiedOutcomes got = store.TakeTaskOutcomes(subscription);
      told.insert(told.end(), got.outcomes.begin(), got.outcomes.end());
    }
    return told;
  }

  // Rows of `tables` (an SQL list of names) read so far, by scans and through indexes, as
  // PostgreSQL counts them: a backend flushes its counts when its connection ends.
  int64_t RowsRead(const std::string& tables) {
    return std::stoll(
        Raw("SELECT sum(seq_tup_read + coalesce(idx_tup_fetch, 0)) FROM pg_stat_user_tables "
            "WHERE relname IN (" +
            tables + ")"));
  }

  // A second process on the same database (its own worker id and leases).
  std::unique_ptr<Store> Other() {
    Result<std::unique_ptr<Store>> store = Store::Open(location_, Options());
    EXPECT_TRUE(store) << store.error().ToString();
    return store ? std::move(*store) : nullptr;
  }
};

// Several stores open one database at once (servers and workers); the schema is migrated once
// and a newer one is refused.
TEST_F(PostgresStoreTest, SeveralProcessesShareOneDatabase) {
  std::vector<std::unique_ptr<Store>> others;
  for (int i = 0; i < 3; ++i)
    others.push_back(Other());
  ASSERT_TRUE(others.back());
  EXPECT_EQ(dut_->schema_version(), 5);  // tasks and workers; unlogged; scene_checks; turns
  EXPECT_EQ(Raw("SELECT relpersistence FROM pg_class WHERE relname = 'tasks'"), "u");
  EXPECT_EQ(Raw("SELECT count(*) FROM schema_version"), "1");
  DB_ASSERT_OK(dut_->PutScene(MakeScene("s1")));
  DB_ASSERT_OK(others[1]->GetScene("s1"));
  others.clear();
  dut_.reset();
  Raw("UPDATE schema_version SET version = 99");
  Result<std::unique_ptr<Store>> refused = Store::Open(location_, Options());
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(refused.error().message.find("99"), std::string::npos);
}

// An unreachable database is kUnavailable, and the message hides the password.
TEST_F(PostgresStoreTest, UnreachableIsUnavailable) {
  Result<std::unique_ptr<Store>> store =
      Store::Open("postgresql://someone:secret@127.0.0.1:1/none?connect_timeout=2", Options());
  ASSERT_FALSE(store);
  EXPECT_EQ(store.error().code, ErrorCode::kUnavailable);
  EXPECT_EQ(store.error().message.find("secret"), std::string::npos) << store.error().message;
}

// Two workers claim different jobs (SKIP LOCKED); a lease is renewed by its holder only; one
// that ran out is recovered by another process, and the first can then neither renew, report
// progress nor finish the job.
TEST_F(PostgresStoreTest, LeasesAndReclaim) {
  std::unique_ptr<Store> other = Other();
  ASSERT_TRUE(other);
  AddScene("s1");
  DB_ASSERT_OK_AND_ASSIGN(a, dut_->EnqueueJob(MakeJob("s1")));
  DB_ASSERT_OK_AND_ASSIGN(b, other->EnqueueJob(MakeJob("s1")));
  DB_ASSERT_OK_AND_ASSIGN(mine, dut_->ClaimNextJob());
  DB_ASSERT_OK_AND_ASSIGN(theirs, other->ClaimNextJob());
  ASSERT_TRUE(mine && theirs);
  EXPECT_NE(mine->id, theirs->id);
  EXPECT_EQ(std::set<std::string>({mine->id, theirs->id}), std::set<std::string>({a.id, b.id}));

  DB_ASSERT_OK_AND_ASSIGN(kept, dut_->RenewLeases({mine->id}));
  EXPECT_TRUE(kept.empty());
  DB_ASSERT_OK_AND_ASSIGN(not_mine, dut_->RenewLeases({theirs->id}));
  EXPECT_EQ(not_mine, std::vector<std::string>{theirs->id});

  // Nothing expired yet: recovery leaves both alone.
  DB_ASSERT_OK_AND_ASSIGN(early, other->RecoverJobs("{}"));
  EXPECT_EQ(early.requeued, 0);
  // `other` renews; `dut_` stops renewing (it hangs or died) and its lease runs out.
  clock_ += Options().lease_ms - 1000;
  DB_ASSERT_OK(other->RenewLeases({theirs->id}));
  clock_ += 2000;
  DB_ASSERT_OK_AND_ASSIGN(late, other->RecoverJobs("{}"));
  EXPECT_EQ(late.requeued, 1);
  DB_ASSERT_OK_AND_ASSIGN(again, other->ClaimNextJob());
  ASSERT_TRUE(again);
  EXPECT_EQ(again->id, mine->id);
  EXPECT_EQ(again->attempts, 2);

  DB_ASSERT_OK_AND_ASSIGN(lost, dut_->RenewLeases({mine->id}));
  EXPECT_EQ(lost, std::vector<std::string>{mine->id});
  DB_ASSERT_OK_AND_ASSIGN(progress, dut_->UpdateJobProgress(mine->id, "{}"));
  EXPECT_FALSE(progress);
  Result<bool> finish = dut_->FinishJob(mine->id, JobState::kSucceeded, "{}", "", "", std::nullopt);
  ASSERT_FALSE(finish);
  EXPECT_EQ(finish.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_EQ(dut_->RequeueJob(mine->id).error().code, ErrorCode::kFailedPrecondition);
  DB_ASSERT_OK(other->FinishJob(mine->id, JobState::kSucceeded, "{}", "", "", std::nullopt));
  EXPECT_EQ(dut_->GetJob(mine->id)->state, JobState::kSucceeded);
}

// A plan whose worker died once too often fails, and the check tasks it published go with it;
// a requeued plan keeps them.
TEST_F(PostgresStoreTest, FailedLostJobTakesItsTasks) {
  AddScene("s1");
  const std::string key(64, 'e');
  auto publish = [&](const std::string& job_id, uint64_t mask) {
    DB_ASSERT_OK(dut_->PublishTasks({CheckTask{key, mask, job_id, "s1", "{}", 0}}));
  };
  JobRecord job = StartJob("s1");
  publish(job.id, 1);
  clock_ += Options().lease_ms + 1;
  DB_ASSERT_OK_AND_ASSIGN(first, dut_->RecoverJobs("{}"));
  EXPECT_EQ(first.requeued, 1);
  EXPECT_EQ(Raw("SELECT count(*) FROM tasks"), "1");
  DB_ASSERT_OK_AND_ASSIGN(again, dut_->ClaimNextJob());
  ASSERT_TRUE(again);
  publish(job.id, 2);
  clock_ += Options().lease_ms + 1;  // attempt 2 of max_attempts 2 lost too
  DB_ASSERT_OK_AND_ASSIGN(second, dut_->RecoverJobs("{}"));
  EXPECT_EQ(second.failed, 1);
  EXPECT_EQ(Raw("SELECT count(*) FROM tasks"), "0");
}

// 4 processes claim 40 jobs at once: every job is claimed exactly once.
TEST_F(PostgresStoreTest, ConcurrentClaimsTakeEachJobOnce) {
  AddScene("s1");
  for (int i = 0; i < 40; ++i)
    DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1")));
  std::vector<std::unique_ptr<Store>> workers;
  for (int i = 0; i < 4; ++i)
    workers.push_back(Other());
  std::mutex mu;
  std::vector<std::string> claimed;
  std::vector<std::thread> threads;
  for (auto& w : workers) {
    threads.emplace_back([&, store = w.get()] {
      for (;;) {
        Result<std::optional<JobRecord>> job = store->ClaimNextJob();
        if (!job || !*job) return;
        std::lock_guard lock(mu);
        claimed.push_back((*job)->id);
      }
    });
  }
  for (auto& t : threads)
    t.join();
  EXPECT_EQ(claimed.size(), 40u);
  EXPECT_EQ(std::set<std::string>(claimed.begin(), claimed.end()).size(), 40u);
  EXPECT_EQ(Raw("SELECT count(*) FROM jobs WHERE attempts = 1 AND state = 'running'"), "40");
}

// A write by one process wakes another's WaitForJobChange (LISTEN/NOTIFY) well before its
// timeout.
// A process that runs no checks and no plans (serve --workers 0) hears of jobs, not of tasks.
TEST_F(PostgresStoreTest, AStoreWithoutTaskNotificationsHearsOnlyOfJobs) {
  StoreOptions options = Options();
  options.task_notifications = false;
  DB_ASSERT_OK_AND_ASSIGN(api, Store::Open(location_, options));
  AddScene("s1");
  uint64_t fresh = 0, changed = 0, jobs = 0;
  api->WaitForNewTasks(&fresh, 200);  // settle: the listener is connected
  api->WaitForTaskChange(&changed, 0);
  api->WaitForJobChange(&jobs, 0);
  DB_ASSERT_OK(dut_->PublishTasks({CheckTask{std::string(64, 'p'), 1, "job1", "s1", "{}", 0}}));
  DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1")));
  EXPECT_TRUE(api->WaitForJobChange(&jobs, 5000));
  EXPECT_FALSE(api->WaitForNewTasks(&fresh, 300));
  EXPECT_FALSE(api->WaitForTaskChange(&changed, 0));
}

TEST_F(PostgresStoreTest, JobChangesAreNotified) {
  std::unique_ptr<Store> other = Other();
  ASSERT_TRUE(other);
  AddScene("s1");
  uint64_t seen = 0;
  other->WaitForJobChange(&seen, 200);  // settle: the listener is connected
  std::thread writer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    (void)dut_->EnqueueJob(MakeJob("s1"));
  });
  const auto start = std::chrono::steady_clock::now();
  bool woke = false;
  while (!woke && std::chrono::steady_clock::now() - start < std::chrono::seconds(10))
    woke = other->WaitForJobChange(&seen, 10000);
  writer.join();
  EXPECT_TRUE(woke);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
}

// Jobs that become queued (new, or requeued) are told apart from the other changes: idle job
// runners wait for those only, not for the progress every running job writes.
TEST_F(PostgresStoreTest, QueuedJobsAreToldApart) {
  std::unique_ptr<Store> other = Other();
  ASSERT_TRUE(other);
  AddScene("s1");
  uint64_t queued = 0, any = 0;
  other->WaitForQueuedJob(&queued, 200);  // settle: the listener is connected
  other->WaitForJobChange(&any, 0);
  DB_ASSERT_OK_AND_ASSIGN(job, dut_->EnqueueJob(MakeJob("s1")));
  EXPECT_TRUE(other->WaitForQueuedJob(&queued, 5000));
  DB_ASSERT_OK_AND_ASSIGN(claimed, dut_->ClaimNextJob());
  ASSERT_TRUE(claimed);
  DB_ASSERT_OK(dut_->UpdateJobProgress(job.id, R"({"level":1})"));
  EXPECT_TRUE(other->WaitForJobChange(&any, 5000));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // both notifications came
  EXPECT_FALSE(other->WaitForQueuedJob(&queued, 0));
  DB_ASSERT_OK(dut_->RequeueJob(job.id));
  EXPECT_TRUE(other->WaitForQueuedJob(&queued, 5000));
}

// The task queue of one plan's checks: publishing twice keeps one task; claims take the oldest
// first and a task once; an expired lease is claimed again by another worker, before queued
// tasks; ends are read by the table and carried to subscribers by the notifications; given-back
// tasks are claimed again; a plan's tasks are deleted at its end.
TEST_F(PostgresStoreTest, CheckTasksLifecycle) {
  std::unique_ptr<Store> other = Other();  // another worker
  ASSERT_TRUE(other);
  const std::string key(64, 'c');
  auto task = [&](uint64_t mask) {
    return CheckTask{key, mask, "job1", "s1", R"({"optimizations":"none"})", 0};
  };
  const uint64_t subscription = other->SubscribeTaskOutcomes(key);
  AddScene("s1");
  DB_ASSERT_OK(dut_->NameCheckKey("s1", key));
  DB_ASSERT_OK(dut_->PublishTasks({task(1), task(2), task(3)}));
  DB_ASSERT_OK(dut_->PublishTasks({task(2), task(4)}));  // 2 is there already
  EXPECT_EQ(Raw("SELECT count(*) FROM tasks"), "4");

  Result<std::vector<CheckTask>> mine = dut_->ClaimTasks(2);
  DB_ASSERT_OK(mine);
  ASSERT_EQ(mine->size(), 2u);
  EXPECT_EQ((*mine)[0].mask, 1u);
  EXPECT_EQ((*mine)[1].mask, 2u);
  EXPECT_EQ((*mine)[0].attempts, 1);
  EXPECT_EQ((*mine)[0].request_json, R"({"optimizations":"none"})");

  // This worker dies holding 1 and 2: after the lease, the other worker claims them first.
  clock_ += Options().lease_ms + 1;
  Result<std::vector<CheckTask>> theirs = other->ClaimTasks(3);
  DB_ASSERT_OK(theirs);
  ASSERT_EQ(theirs->size(), 3u);
  EXPECT_EQ((*theirs)[0].mask, 1u);
  EXPECT_EQ((*theirs)[0].attempts, 2);
  EXPECT_EQ((*theirs)[1].mask, 2u);
  EXPECT_EQ((*theirs)[2].mask, 3u);

  TaskOutcome stable{key, 1, Verdict::kStable, true, "", 4};
  TaskOutcome unstable{key, 2, Verdict::kUnstable, false, "", 5};
  DB_ASSERT_OK(other->CompleteTasks({stable, unstable}));
  Result<std::vector<TaskOutcome>> ended = dut_->EndedTasks(key, {1, 2, 3, 4});
  DB_ASSERT_OK(ended);
  ASSERT_EQ(ended->size(), 2u);
  Result<std::vector<StoredVerdict>> kept = dut_->GetVerdicts(key);
  DB_ASSERT_OK(kept);
  EXPECT_EQ(kept->size(), 2u);

  // The notification carried both outcomes to the subscriber, with no query.
  const std::vector<TaskOutcome> carried = Told(*other, subscription, 2);
  ASSERT_EQ(carried.size(), 2u);
  EXPECT_EQ(carried[0].mask, 1u);
  EXPECT_EQ(carried[0].verdict, Verdict::kStable);
  EXPECT_TRUE(carried[0].decided_by_statics);
  EXPECT_EQ(carried[1].verdict, Verdict::kUnstable);

  // A failed check is told without its error: the subscriber is asked to look it up.
  TaskOutcome failed{key, 3, Verdict::kUndecided, false, "the check failed", 1};
  DB_ASSERT_OK(other->CompleteTasks({failed}));
  bool look_up = false;
  uint64_t seen = 0;
  const auto start = std::chrono::steady_clock::now();
  while (!look_up && std::chrono::steady_clock::now() - start < std::chrono::seconds(5)) {
    other->WaitForTaskChange(&seen, 200);
    look_up = other->TakeTaskOutcomes(subscription).look_up;
  }
  EXPECT_TRUE(look_up);
  ended = dut_->EndedTasks(key, {3});
  DB_ASSERT_OK(ended);
  ASSERT_EQ(ended->size(), 1u);
  EXPECT_EQ((*ended)[0].error, "the check failed");
  EXPECT_EQ(dut_->GetVerdicts(key)->size(), 2u);  // a failure is not remembered

  // Given back (a worker that stops): claimed again without counting the attempt.
  Result<std::vector<CheckTask>> last = other->ClaimTasks(5);
  DB_ASSERT_OK(last);
  ASSERT_EQ(last->size(), 1u);
  EXPECT_EQ((*last)[0].mask, 4u);
  DB_ASSERT_OK(other->ReleaseTasks(*last));
  last = dut_->ClaimTasks(5);
  DB_ASSERT_OK(last);
  ASSERT_EQ(last->size(), 1u);
  EXPECT_EQ((*last)[0].attempts, 1);

  Result<TaskCounts> counts = dut_->CountTasks();
  DB_ASSERT_OK(counts);
  int64_t done = 0;
  for (const TaskCounts::Row& row : counts->tasks)
    if (row.state == "done") done += row.count;
  EXPECT_EQ(done, 2);
  // The plan ended: its tasks go, except the one a worker still runs.
  DB_ASSERT_OK(dut_->DeleteTasks("job1"));
  EXPECT_EQ(Raw("SELECT count(*) FROM tasks"), "1");
  other->UnsubscribeTaskOutcomes(subscription);
  EXPECT_TRUE(other->TakeTaskOutcomes(subscription).look_up);  // an unknown subscription
}

// A store listens before Open returns: an outcome told at once reaches its subscription by
// the notification (not only by a later look-up), ten times over.
TEST_F(PostgresStoreTest, AStoreJustOpenedMissesNoNotification) {
  const std::string key = "k";
  for (uint64_t round = 1; round <= 10; ++round) {
    std::unique_ptr<Store> other = Other();
    ASSERT_TRUE(other);
    const uint64_t subscription = other->SubscribeTaskOutcomes(key);
    DB_ASSERT_OK(dut_->CompleteTasks({TaskOutcome{key, round, Verdict::kStable, false, "", 1}}));
    const std::vector<TaskOutcome> carried = Told(*other, subscription, 1);
    ASSERT_EQ(carried.size(), 1u) << "round " << round;
    EXPECT_EQ(carried[0].mask, round);
  }
}

// Tasks of several plans (or keys) published together are one transaction: a claimer told of
// the first run of them finds them all, not a part.
TEST_F(PostgresStoreTest, ABatchOfSeveralPlansIsPublishedAtOnce) {
  Raw("CREATE TABLE inserts (tx xid8); "
      "CREATE FUNCTION note_insert() RETURNS trigger LANGUAGE plpgsql AS "
      "$$ BEGIN INSERT INTO inserts VALUES (pg_current_xact_id()); RETURN NULL; END $$; "
      "CREATE TRIGGER noted AFTER INSERT ON tasks FOR EACH STATEMENT "
      "EXECUTE FUNCTION note_insert()");
  DB_ASSERT_OK(dut_->PublishTasks({CheckTask{std::string(64, 'a'), 1, "job1", "s1", "{}", 0},
                                   CheckTask{std::string(64, 'b'), 1, "job2", "s1", "{}", 0},
                                   CheckTask{std::string(64, 'c'), 1, "job3", "s1", "{}", 0}}));
  EXPECT_EQ(Raw("SELECT count(*) FROM inserts"), "1");  // one statement for the batch
  EXPECT_EQ(Raw("SELECT count(DISTINCT tx) FROM inserts"), "1");
  EXPECT_EQ(Raw("SELECT count(*) FROM tasks WHERE state = 'queued'"), "3");
}

// Plans share the queue by turns, not first come first served: a plan published after another
// one's long level has its tasks claimed between that level's, and later tasks of the first
// plan (more of its level, its children) go behind what is queued already.
TEST_F(PostgresStoreTest, PlansTakeTurnsInTheQueue) {
  const std::string big(64, 'f'), small(64, 'g');
  std::vector<CheckTask> level;
  for (uint64_t m = 1; m <= 40; ++m)
    level.push_back(CheckTask{big, m, "job1", "s1", "{}", 0});
  DB_ASSERT_OK(dut_->PublishTasks(level));
  DB_ASSERT_OK_AND_ASSIGN(first, dut_->ClaimTasks(4));  // the first plan has begun
  ASSERT_EQ(first.size(), 4u);
  std::vector<CheckTask> other;
  for (uint64_t m = 1; m <= 5; ++m)
    other.push_back(CheckTask{small, m, "job2", "s2", "{}", 0});
  DB_ASSERT_OK(dut_->PublishTasks(other));
  DB_ASSERT_OK(dut_->PublishTasks({CheckTask{big, 100, "job1", "s1", "{}", 0}}));
  DB_ASSERT_OK_AND_ASSIGN(next, dut_->ClaimTasks(10));
  ASSERT_EQ(next.size(), 10u);
  std::vector<std::string> plans;
  for (const CheckTask& t : next)
    plans.push_back(t.job_id);
  // Turn by turn, the second plan's first task with the first plan's fifth.
  EXPECT_EQ(plans, (std::vector<std::string>{"job1", "job2", "job1", "job2", "job1", "job2", "job1",
                                             "job2", "job1", "job2"}));
  EXPECT_EQ(next[0].mask, 5u);
  EXPECT_EQ(next[1].mask, 1u);
  DB_ASSERT_OK_AND_ASSIGN(rest, dut_->ClaimTasks(100));
  ASSERT_EQ(rest.size(), 32u);
  EXPECT_EQ(rest.back().mask, 100u);  // behind the rest of its level
}

// A database of version 4 (before turns) keeps its queued tasks: they have turn 0, first.
TEST_F(PostgresStoreTest, TasksQueuedBeforeTurnsAreClaimedFirst) {
  const std::string key(64, 'j');
  PublishMasks(key, 2);
  Raw("DROP INDEX tasks_ready; DROP INDEX tasks_by_job; ALTER TABLE tasks DROP COLUMN turn; "
      "CREATE INDEX tasks_ready ON tasks (seq) WHERE state = 'queued'; "
      "CREATE INDEX tasks_by_job ON tasks (job_id); UPDATE schema_version SET version = 4");
  Reopen();
  EXPECT_EQ(dut_->schema_version(), 5);
  DB_ASSERT_OK(dut_->PublishTasks({CheckTask{key, 9, "job2", "s1", "{}", 0}}));
  DB_ASSERT_OK_AND_ASSIGN(claimed, dut_->ClaimTasks(3));
  ASSERT_EQ(claimed.size(), 3u);
  EXPECT_EQ(claimed[0].mask, 1u);
  EXPECT_EQ(claimed[1].mask, 2u);
  EXPECT_EQ(claimed[2].mask, 9u);
}

// The children a worker publishes take their plan's turns too: they do not go ahead of another
// plan's queued tasks.
TEST_F(PostgresStoreTest, ChildrenTakeTheirPlansTurns) {
  const std::string a(64, 'h'), b(64, 'i');
  DB_ASSERT_OK(dut_->PublishTasks({CheckTask{a, 0b111, "job1", "s1", "{}", 0}}));
  DB_ASSERT_OK_AND_ASSIGN(parent, dut_->ClaimTasks(1));
  ASSERT_EQ(parent.size(), 1u);
  std::vector<CheckTask> queued;
  for (uint64_t m = 1; m <= 4; ++m)
    queued.push_back(CheckTask{b, m, "job2", "s2", "{}", 0});
  DB_ASSERT_OK(dut_->PublishTasks(queued));
  TaskOutcome stable{a, 0b111, Verdict::kStable, false, "", 1};
  stable.with_children = true;
  DB_ASSERT_OK(dut_->CompleteTasks({stable}));  // 110, 101 and 011
  DB_ASSERT_OK_AND_ASSIGN(next, dut_->ClaimTasks(7));
  std::vector<std::string> plans;
  for (const CheckTask& t : next)
    plans.push_back(t.job_id);
  // The first plan's first turn went to the parent; from the second on, the plans alternate
  // (first come first served within a turn). First come first served alone would give job2
  // four times, then job1.
  EXPECT_EQ(plans,
            (std::vector<std::string>{"job2", "job2", "job1", "job2", "job1", "job2", "job1"}));
}

// A claim ahead of free threads leaves the queue's last tasks to others; a claim for a free
// thread takes them.
TEST_F(PostgresStoreTest, ClaimAheadLeavesTheLastTasks) {
  const std::string key(64, 'd');
  PublishMasks(key, 3);
  Result<std::vector<CheckTask>> ahead = dut_->ClaimTasks(5, 1);
  DB_ASSERT_OK(ahead);
  EXPECT_EQ(ahead->size(), 2u);  // 3 queued, 1 left
  ahead = dut_->ClaimTasks(5, 1);
  DB_ASSERT_OK(ahead);
  EXPECT_TRUE(ahead->empty());
  Result<std::vector<CheckTask>> free_thread = dut_->ClaimTasks(5, 0);
  DB_ASSERT_OK(free_thread);
  ASSERT_EQ(free_thread->size(), 1u);
  EXPECT_EQ((*free_thread)[0].mask, 3u);
}

// A claim for free threads and ahead of them at once: the free threads get `at_least` tasks
// whatever is left, the claim ahead only what the queue holds beyond `leave`.
TEST_F(PostgresStoreTest, FreeThreadsGetTheirTasksBeyondTheLeftOnes) {
  const std::string key(64, 'e');
  PublishMasks(key, 6);
  Result<std::vector<CheckTask>> claimed = dut_->ClaimTasks(4, 2, 1);
  DB_ASSERT_OK(claimed);
  EXPECT_EQ(claimed->size(), 4u);  // 6 queued, 2 left: the ahead part covers the free thread
  claimed = dut_->ClaimTasks(4, 2, 0);
  DB_ASSERT_OK(claimed);
  EXPECT_TRUE(claimed->empty());  // only the 2 left
  claimed = dut_->ClaimTasks(4, 2, 1);
  DB_ASSERT_OK(claimed);
  ASSERT_EQ(claimed->size(), 1u);  // a free thread takes one of them
  EXPECT_EQ((*claimed)[0].mask, 5u);
  claimed = dut_->ClaimTasks(4, 2, 3);
  DB_ASSERT_OK(claimed);
  ASSERT_EQ(claimed->size(), 1u);  // three free threads, one task
  EXPECT_EQ((*claimed)[0].mask, 6u);
}

// Renewed leases keep a worker's tasks from being claimed as expired; only the renewing
// worker's own tasks are renewed.
TEST_F(PostgresStoreTest, RenewedLeasesKeepTheTasks) {
  std::unique_ptr<Store> other = Other();
  ASSERT_TRUE(other);
  const std::string key(64, 'g');
  PublishMasks(key, 3);
  Result<std::vector<CheckTask>> mine = dut_->ClaimTasks(2);
  DB_ASSERT_OK(mine);
  ASSERT_EQ(mine->size(), 2u);
  clock_ += Options().lease_ms / 2;
  DB_ASSERT_OK(other->RenewTaskLeases(*mine));  // not its tasks: nothing changes
  DB_ASSERT_OK(dut_->RenewTaskLeases({(*mine)[0]}));
  clock_ += Options().lease_ms / 2 + 1;  // the first lease is over, the renewed one is not
  Result<std::vector<CheckTask>> theirs = other->ClaimTasks(5);
  DB_ASSERT_OK(theirs);
  ASSERT_EQ(theirs->size(), 2u);
  EXPECT_EQ((*theirs)[0].mask, 2u);  // expired first
  EXPECT_EQ((*theirs)[1].mask, 3u);
  EXPECT_EQ(Raw("SELECT worker FROM tasks WHERE mask = 1"), dut_->worker_id());
}

// A renewal passes over a task whose row another statement holds (the worker's own outcome
// write ends it): it neither waits for it nor holds up the other tasks' leases.
TEST_F(PostgresStoreTest, RenewalsDoNotWaitForTasksBeingEnded) {
  const std::string key(64, 'q');
  PublishMasks(key, 2);
  DB_ASSERT_OK_AND_ASSIGN(mine, dut_->ClaimTasks(2));
  ASSERT_EQ(mine.size(), 2u);
  DB_ASSERT_OK_AND_ASSIGN(holder, pg::Connection::Connect(location_));
  DB_ASSERT_OK(holder.Run("BEGIN"));
  DB_ASSERT_OK(holder.Run("SELECT 1 FROM tasks WHERE mask = 1 FOR UPDATE"));
  const std::string before = Raw("SELECT lease_until_ms FROM tasks WHERE mask = 1");
  clock_ += 1000;
  std::atomic<bool> renewed{false};
  std::thread renew([&] {
    EXPECT_TRUE(dut_->RenewTaskLeases(mine));
    renewed = true;
  });
  for (int i = 0; i < 500 && !renewed; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  const bool in_time = renewed;
  DB_ASSERT_OK(holder.Run("ROLLBACK"));
  renew.join();
  EXPECT_TRUE(in_time) << "the renewal waited for the held row";
  EXPECT_EQ(Raw("SELECT lease_until_ms FROM tasks WHERE mask = 1"), before);
  EXPECT_EQ(Raw("SELECT lease_until_ms FROM tasks WHERE mask = 2"),
            std::to_string(clock_.load() + Options().lease_ms));
}

// A worker that found no task waits for tasks published or given back; other workers' ends
// (which plans wait for) do not wake it.
TEST_F(PostgresStoreTest, NewTasksWakeTheClaimersAndEndsDoNot) {
  std::unique_ptr<Store> other = Other();
  ASSERT_TRUE(other);
  const std::string key(64, 'h');
  uint64_t fresh = 0, changed = 0;
  other->WaitForNewTasks(&fresh, 200);  // settle: the listener is connected
  other->WaitForTaskChange(&changed, 0);
  DB_ASSERT_OK(dut_->PublishTasks({CheckTask{key, 1, "job1", "s1", "{}", 0}}));
  EXPECT_TRUE(other->WaitForNewTasks(&fresh, 5000));
  EXPECT_TRUE(other->WaitForTaskChange(&changed, 5000));
  Result<std::vector<CheckTask>> claimed = dut_->ClaimTasks(1);
  DB_ASSERT_OK(claimed);
  ASSERT_EQ(claimed->size(), 1u);
  DB_ASSERT_OK(dut_->CompleteTasks({TaskOutcome{key, 1, Verdict::kStable, false, "", 1}}));
  EXPECT_TRUE(other->WaitForTaskChange(&changed, 5000));  // the end is told
  EXPECT_FALSE(other->WaitForNewTasks(&fresh, 300));      // but brings no task
  claimed = dut_->ClaimTasks(1);                          // nothing left
  DB_ASSERT_OK(claimed);
  EXPECT_TRUE(claimed->empty());
}

// A stable outcome that asks for its children publishes them in the same statement, as tasks of
// its plan in the plan's order, but those with a task or a remembered verdict, and tells the
// claimers; an unstable one, one that does not ask, or one whose plan ended, publishes none.
TEST_F(PostgresStoreTest, AStableOutcomePublishesItsChildren) {
  std::unique_ptr<Store> other = Other();
  ASSERT_TRUE(other);
  const std::string key(64, 'k');
  uint64_t fresh = 0;
  other->WaitForNewTasks(&fresh, 200);  // settle: the listener is connected
  DB_ASSERT_OK(dut_->PutVerdicts(key, {StoredVerdict{0b1011, Verdict::kStable, false}}));
  DB_ASSERT_OK(dut_->PublishTasks({CheckTask{key, 0b1111, "job1", "s1", "{\"r\":1}", 0},
                                   CheckTask{key, 0b0111, "job1", "s1", "{\"r\":1}", 0},
                                   CheckTask{key, 0b0011, "job1", "s1", "{\"r\":1}", 0}}));
  DB_ASSERT_OK_AND_ASSIGN(claimed, dut_->ClaimTasks(3));
  ASSERT_EQ(claimed.size(), 3u);
  (void)other->WaitForNewTasks(&fresh, 0);
  TaskOutcome parent{key, 0b1111, Verdict::kStable, false, "", 1};
  TaskOutcome unstable{key, 0b0111, Verdict::kUnstable, false, "", 1};
  TaskOutcome silent{key, 0b0011, Verdict::kStable, false, "", 1};  // does not ask
  parent.with_children = unstable.with_children = true;
  DB_ASSERT_OK(dut_->CompleteTasks({parent, unstable, silent}));
  EXPECT_TRUE(other->WaitForNewTasks(&fresh, 5000));
  // 1111's children: 1110 and 1101 are new, 1011 is remembered, 0111 is a task already.
  DB_ASSERT_OK_AND_ASSIGN(children, other->ClaimTasks(10));
  ASSERT_EQ(children.size(), 2u);
  EXPECT_EQ(children[0].mask, 0b1110u);
  EXPECT_EQ(children[1].mask, 0b1101u);
  for (const CheckTask& t : children) {
    EXPECT_EQ(t.check_key, key);
    EXPECT_EQ(t.job_id, "job1");
    EXPECT_EQ(t.scene_id, "s1");
    EXPECT_EQ(t.request_json, "{\"r\":1}");
    EXPECT_EQ(t.attempts, 1);
  }
  // Ending a task that is not running (a second run of it) publishes nothing.
  DB_ASSERT_OK(dut_->CompleteTasks({parent}));
  DB_ASSERT_OK_AND_ASSIGN(none, other->ClaimTasks(10));
  EXPECT_TRUE(none.empty());
  // Nor does one whose plan ended while it ran (a cancel): its outcome is still stored.
  DB_ASSERT_OK(dut_->PublishTasks({CheckTask{key, 0b110000, "job2", "s1", "{}", 0}}));
  DB_ASSERT_OK_AND_ASSIGN(running, dut_->ClaimTasks(1));
  ASSERT_EQ(running.size(), 1u);
  DB_ASSERT_OK(dut_->DeleteTasks("job2"));
  TaskOutcome late{key, 0b110000, Verdict::kStable, false, "", 1};
  late.with_children = true;
  DB_ASSERT_OK(dut_->CompleteTasks({late}));
  DB_ASSERT_OK_AND_ASSIGN(orphans, other->ClaimTasks(10));
  EXPECT_TRUE(orphans.empty());
  DB_ASSERT_OK_AND_ASSIGN(ended, dut_->EndedTasks(key, {0b110000}));
  ASSERT_EQ(ended.size(), 1u);
  EXPECT_EQ(ended[0].verdict, Verdict::kStable);
}

// An outcome write that waits for a task's row (its lease being renewed) ends the task once
// the renewal committed, although the row it then finds is newer than the statement.
TEST_F(PostgresStoreTest, AnOutcomeAfterARenewalEndsItsTask) {
  const std::string key(64, 'r');
  PublishMasks(key, 1);
  DB_ASSERT_OK_AND_ASSIGN(mine, dut_->ClaimTasks(1));
  ASSERT_EQ(mine.size(), 1u);
  DB_ASSERT_OK_AND_ASSIGN(holder, pg::Connection::Connect(location_));
  DB_ASSERT_OK(holder.Run("BEGIN"));
  DB_ASSERT_OK(holder.Run("UPDATE tasks SET lease_until_ms = lease_until_ms + 1 WHERE mask = 1"));
  Result<void> written;
  std::thread write([&] {
    written = dut_->CompleteTasks({TaskOutcome{key, 1, Verdict::kStable, false, "", 1}});
  });
  bool waits = false;
  for (int i = 0; i < 1000 && !waits; ++i) {
    waits = Raw("SELECT count(*) FROM pg_stat_activity WHERE wait_event_type = 'Lock'") == "1";
    if (!waits) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  DB_ASSERT_OK(holder.Run("COMMIT"));
  write.join();
  EXPECT_TRUE(waits);
  EXPECT_TRUE(written) << written.error().ToString();
  EXPECT_EQ(Raw("SELECT state || ' ' || verdict FROM tasks WHERE mask = 1"), "done 0");  // stable
}

// A worker's claims and outcome writes read the rows they need through the indexes, whatever
// the table holds (here 3,000 tasks, 2,000 of them running, and 2,000 verdicts): its statements are
// planned once per connection (generic plans), and a join that hashes or scans the whole table
// costs each claim the queue's length. The plans are made first on an empty table, as for a
// worker that starts before any plan: there the planner prefers sequential scans (a claim read
// every row of the table until the worker stopped).
TEST_F(PostgresStoreTest, WorkersStatementsScanNoTable) {
  StoreOptions options = Options();
  options.generic_plans = true;
  DB_ASSERT_OK_AND_ASSIGN(worker, Store::Open(location_, options));
  const std::string key(64, 'z');
  ASSERT_TRUE(dut_->PutScene(MakeScene("s1")));
  Raw("VACUUM ANALYZE tasks");
  DB_ASSERT_OK(dut_->PublishTasks({CheckTask{std::string(64, 'y'), 1, "job0", "s1", "{}", 0}}));
  {
    DB_ASSERT_OK_AND_ASSIGN(first, worker->ClaimTasks(6, 2, 1));
    ASSERT_EQ(first.size(), 1u);
    TaskOutcome outcome{first[0].check_key, 1, Verdict::kStable, false, "", 1};
    outcome.with_children = true;
    DB_ASSERT_OK(worker->CompleteTasks({outcome}));
  }
  std::vector<StoredVerdict> known;
  for (uint64_t m = 1; m <= 2000; ++m)
    known.push_back(StoredVerdict{m << 20, Verdict::kUnstable, false});
  DB_ASSERT_OK(dut_->PutVerdicts(key, known));
  std::vector<CheckTask> tasks;
  for (uint64_t m = 1; m <= 3000; ++m)
    tasks.push_back(CheckTask{key, (m << 8) | 0b111, "job1", "s1", "{}", 0});
  DB_ASSERT_OK(dut_->PublishTasks(tasks));
  // Another worker runs 2,000 of them.
  for (int i = 0; i < 20; ++i)
    DB_ASSERT_OK(dut_->ClaimTasks(100, 0, 0));
  // The rows that statements read, by scans and through indexes.
  const auto rows_read = [&] {
    return RowsRead("'tasks', 'verdicts'");
  };
  // Statistics are flushed by a backend when it ends: the stores' connections end with them.
  dut_.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const int64_t before = rows_read();
  for (int round = 0; round < 5; ++round) {
    DB_ASSERT_OK_AND_ASSIGN(claimed, worker->ClaimTasks(6, 2, 0));
    ASSERT_EQ(claimed.size(), 6u);
    std::vector<TaskOutcome> outcomes;
    for (const CheckTask& t : claimed) {
      outcomes.push_back(TaskOutcome{key, t.mask, Verdict::kStable, false, "", 1});
      outcomes.back().with_children = true;
    }
    DB_ASSERT_OK(worker->CompleteTasks(outcomes));
  }
  worker.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  // 30 tasks claimed and ended, with 90 children looked up in both tables: a few hundred rows.
  const int64_t read = rows_read() - before;
  std::printf("rows of tasks and verdicts read by 5 claims and outcome writes: %lld\n",
              static_cast<long long>(read));
  EXPECT_LT(read, 1000);
  EXPECT_EQ(Raw("SELECT count(*) FROM tasks WHERE state = 'done'"), "31");
  Open();
}

// The rarer statements of a worker (lease renewals every few seconds, give-backs to a hungry
// worker or at a stop, the look-ups of a plan's ended tasks, a plan's deletion of its tasks)
// also read their rows through the indexes. As above, they are planned first beside an empty
// table, then run beside 3,000 tasks, 2,000 of them running on another worker.
TEST_F(PostgresStoreTest, AWorkersRareStatementsScanNoTable) {
  StoreOptions options = Options();
  options.generic_plans = true;
  options.worker_id = "rare";
  DB_ASSERT_OK_AND_ASSIGN(worker, Store::Open(location_, options));
  const std::string key(64, 'q');
  ASSERT_TRUE(dut_->PutScene(MakeScene("s1")));
  Raw("VACUUM ANALYZE tasks");
  // Each statement once on the empty table: the plans it keeps.
  const CheckTask lone{std::string(64, 'p'), 1, "job0", "s1", "{}", 0};
  DB_ASSERT_OK(worker->PublishTasks({lone}));
  DB_ASSERT_OK_AND_ASSIGN(first, worker->ClaimTasks(1, 0, 1));
  ASSERT_EQ(first.size(), 1u);
  DB_ASSERT_OK(worker->RenewTaskLeases(first));
  DB_ASSERT_OK(worker->ReleaseTasks(first));
  DB_ASSERT_OK(worker->EndedTasks(lone.check_key, {1}));
  DB_ASSERT_OK(worker->DeleteTasks("job0"));
  // Two plans of 1,500 tasks each; another worker runs 2,000 of them (by turns: about 1,000 of
  // each plan).
  std::vector<CheckTask> tasks;
  for (uint64_t m = 1; m <= 3000; ++m)
    tasks.push_back(CheckTask{key, (m << 8) | 0b111, m <= 1500 ? "job1" : "job2", "s1", "{}", 0});
  DB_ASSERT_OK(dut_->PublishTasks(tasks));
  for (int i = 0; i < 20; ++i)
    DB_ASSERT_OK(dut_->ClaimTasks(100, 0, 0));
  std::vector<uint64_t> ended_masks;
  {
    // 100 of the other worker's tasks end, so that look-ups of ended tasks find some.
    DB_ASSERT_OK_AND_ASSIGN(running, dut_->ClaimTasks(100, 0, 0));
    ASSERT_EQ(running.size(), 100u);
    std::vector<TaskOutcome> outcomes;
    for (const CheckTask& t : running) {
      outcomes.push_back(TaskOutcome{key, t.mask, Verdict::kUnstable, false, "", 1});
      ended_masks.push_back(t.mask);
    }
    DB_ASSERT_OK(dut_->CompleteTasks(outcomes));
  }
  DB_ASSERT_OK_AND_ASSIGN(mine, worker->ClaimTasks(6, 0, 6));
  ASSERT_EQ(mine.size(), 6u);
  // What the give-back and the deletion leave: the other worker's running tasks of job2, of no
  // plan now; job1's queued tasks and the ones given back.
  const std::string running_of_job2 =
      Raw("SELECT count(*) FROM tasks WHERE job_id = 'job2' AND state = 'running' AND worker <> "
          "'rare'");
  ASSERT_NE(running_of_job2, "0");
  ASSERT_NE(running_of_job2, Raw("SELECT count(*) FROM tasks WHERE job_id = 'job2'"));
  const std::string queued_of_job1 = Raw(
      "SELECT count(*) FROM tasks WHERE job_id = 'job1' AND (state = 'queued' OR worker = 'rare')");
  const auto rows_read = [&] {
    return RowsRead("'tasks'");
  };
  dut_.reset();  // its statistics are flushed when its connections end
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const int64_t before = rows_read();
  for (int round = 0; round < 5; ++round) {
    DB_ASSERT_OK(worker->RenewTaskLeases(mine));
    DB_ASSERT_OK_AND_ASSIGN(
        ended, worker->EndedTasks(key, {ended_masks.begin(), ended_masks.begin() + 6}));
    EXPECT_EQ(ended.size(), 6u);
  }
  DB_ASSERT_OK(worker->ReleaseTasks(mine));
  DB_ASSERT_OK(worker->DeleteTasks("job2"));  // a plan that ended: its 1,500 tasks
  worker.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const int64_t read = rows_read() - before;
  std::printf("rows of tasks read by 5 renewals and look-ups, a give-back and a deletion: %lld\n",
              static_cast<long long>(read));
  // The deletion reads each of its plan's tasks twice (by plan, then locked by key); the rest
  // read about a hundred rows (3,085 in all; the statements before read 30,585).
  EXPECT_LT(read, 3500);
  EXPECT_EQ(Raw("SELECT count(*) FROM tasks WHERE job_id = 'job2'"), "0");
  EXPECT_EQ(Raw("SELECT count(*) FROM tasks WHERE job_id = ''"), running_of_job2);
  EXPECT_EQ(Raw("SELECT count(*) FROM tasks WHERE worker = 'rare'"), "0");
  EXPECT_EQ(Raw("SELECT count(*) FROM tasks WHERE state = 'queued' AND job_id = 'job1'"),
            queued_of_job1);
  Open();
}

// Jobs accumulate: a deployment keeps every ended job. A job's claim, progress and end read
// the queued and running jobs and the job itself, not the history, both on a worker's sessions
// (planned once, here first beside an empty table) and on a server's (planned at each run).
TEST_F(PostgresStoreTest, JobStatementsReadNoHistory) {
  StoreOptions options = Options();
  options.generic_plans = true;
  DB_ASSERT_OK_AND_ASSIGN(worker, Store::Open(location_, options));
  ASSERT_TRUE(dut_->PutScene(MakeScene("s1")));
  Raw("VACUUM ANALYZE jobs");
  {
    DB_ASSERT_OK_AND_ASSIGN(none, worker->ClaimNextJob());
    ASSERT_FALSE(none);
    DB_ASSERT_OK_AND_ASSIGN(lone, dut_->EnqueueJob(MakeJob("s1")));
    DB_ASSERT_OK_AND_ASSIGN(claimed, worker->ClaimNextJob());
    ASSERT_TRUE(claimed);
    DB_ASSERT_OK(worker->UpdateJobProgress(claimed->id, "{}"));
    DB_ASSERT_OK(
        worker->FinishJob(claimed->id, JobState::kSucceeded, "{}", "{}", "", std::nullopt));
    DB_ASSERT_OK(worker->RecoverJobs("{}"));
  }
  // 5,000 ended jobs of 50 owners, then 8 queued ones.
  Raw("INSERT INTO jobs (id, kind, scene_id, state, request_json, created_at_ms, owner) "
      "SELECT 'old' || g, 'plan', 's1', 'succeeded', '{}', g, 'owner' || (g % 50) "
      "FROM generate_series(1, 5000) AS g RETURNING 1");
  for (int i = 0; i < 8; ++i)
    DB_ASSERT_OK(dut_->EnqueueJob(MakeJob("s1", 10000 + i)));
  const auto rows_read = [&] {
    return RowsRead("'jobs'");
  };
  // Three jobs claimed, told of progress and ended, and one claimed whose lease then runs out
  // and that a sweep for lost jobs queues again, on `store`.
  const auto run_three = [&](Store& store) {
    for (int i = 0; i < 3; ++i) {
      DB_ASSERT_OK_AND_ASSIGN(claimed, store.ClaimNextJob());
      ASSERT_TRUE(claimed);
      DB_ASSERT_OK(store.UpdateJobProgress(claimed->id, "{}"));
      DB_ASSERT_OK(
          store.FinishJob(claimed->id, JobState::kSucceeded, "{}", "{}", "", std::nullopt));
    }
    DB_ASSERT_OK_AND_ASSIGN(lost, store.ClaimNextJob());
    ASSERT_TRUE(lost);
    Raw("UPDATE jobs SET lease_until_ms = 0 WHERE id = '" + lost->id + "' RETURNING 1");
    DB_ASSERT_OK_AND_ASSIGN(swept, store.RecoverJobs("{}"));
    EXPECT_EQ(swept.requeued, 1);
  };
  dut_.reset();  // statistics are flushed when a store's connections end
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  int64_t before = rows_read();
  run_three(*worker);
  worker.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const int64_t on_worker = rows_read() - before;
  Open();
  before = rows_read();
  run_three(*dut_);
  dut_.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const int64_t on_server = rows_read() - before;
  std::printf(
      "rows of jobs read by 3 jobs run and a sweep, beside 5,000 ended jobs: %lld on a "
      "worker's sessions, %lld on a server's\n",
      static_cast<long long>(on_worker), static_cast<long long>(on_server));
  // Before the claim updated its job by id as a value: 20,081 on a worker's sessions (each
  // claim walked all 5,000 jobs); 49 and 32 now.
  EXPECT_LT(on_worker, 200);
  EXPECT_LT(on_server, 200);
  Open();
  EXPECT_EQ(Raw("SELECT count(*) FROM jobs WHERE state = 'succeeded'"), "5007");
  EXPECT_EQ(Raw("SELECT count(*) FROM jobs WHERE state = 'queued'"), "2");
}

// Two workers whose outcomes have children in common insert them in one order, by mask, and
// never wait for each other in a cycle. Here worker A's parents come first in the queue and
// give children X, then W, then Y (by parent, then by body); worker B's give Y, then X. An
// open transaction holds W, so A stops after X; B goes in meanwhile. In the plan's order, B
// would take Y and wait for A's X, A would then wait for B's Y: PostgreSQL would break that
// deadlock after deadlock_timeout (1 s) and fail one of the writes.
TEST_F(PostgresStoreTest, CrossingChildrenOfTwoWorkersDoNotDeadlock) {
  std::unique_ptr<Store> other = Other();
  ASSERT_TRUE(other);
  const std::string key(64, 'x');
  const uint64_t x = 0b00011, y = 0b01100, w = 0b10100;
  // Every other child of the four parents is remembered already: not published.
  std::vector<StoredVerdict> known;
  for (uint64_t m : {0b00110, 0b00101, 0b11000, 0b01001, 0b01010})
    known.push_back(StoredVerdict{m, Verdict::kUnstable, false});
  DB_ASSERT_OK(dut_->PutVerdicts(key, known));
  std::vector<CheckTask> parents;
  for (uint64_t m : {0b00111, 0b11100, 0b01101, 0b01011})  // A's two, then B's two
    parents.push_back(CheckTask{key, m, "job1", "s1", "{}", 0});
  DB_ASSERT_OK(dut_->PublishTasks(parents));
  DB_ASSERT_OK_AND_ASSIGN(a_claimed, dut_->ClaimTasks(2));
  DB_ASSERT_OK_AND_ASSIGN(b_claimed, other->ClaimTasks(2));
  ASSERT_EQ(a_claimed.size(), 2u);
  ASSERT_EQ(b_claimed.size(), 2u);
  const auto outcomes = [&](const std::vector<CheckTask>& claimed) {
    std::vector<TaskOutcome> out;
    for (const CheckTask& t : claimed) {
      out.push_back(TaskOutcome{key, t.mask, Verdict::kStable, false, "", 1});
      out.back().with_children = true;
    }
    return out;
  };
  EXPECT_EQ(a_claimed[0].mask, 0b00111u);

  DB_ASSERT_OK_AND_ASSIGN(holder, pg::Connection::Connect(location_));
  DB_ASSERT_OK(holder.Run("BEGIN"));
  DB_ASSERT_OK(
      holder.Run("INSERT INTO tasks (check_key, mask, job_id, scene_id, request_json, "
                 "created_at_ms) VALUES ($1, $2, 'job1', 's1', '{}', 0)",
                 key, static_cast<int64_t>(w)));
  // Waits until `count` other backends wait for a lock (at most 10 s).
  const auto waiting = [&](int count) {
    for (int i = 0; i < 1000; ++i) {
      if (Raw("SELECT count(*) FROM pg_stat_activity WHERE wait_event_type = 'Lock'") ==
          std::to_string(count)) {
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  };
  Result<void> a_written, b_written;
  std::thread a([&] {
    a_written = dut_->CompleteTasks(outcomes(a_claimed));
  });
  const bool a_waits = waiting(1);
  std::thread b([&] {
    b_written = other->CompleteTasks(outcomes(b_claimed));
  });
  const bool b_waits = waiting(2);
  DB_ASSERT_OK(holder.Run("ROLLBACK"));
  a.join();
  b.join();
  EXPECT_TRUE(a_waits);
  EXPECT_TRUE(b_waits);
  EXPECT_TRUE(a_written) << a_written.error().ToString();
  EXPECT_TRUE(b_written) << b_written.error().ToString();
  // Each child is queued once, in its plan's order of turns: A's X, W, Y, then B's (none new).
  DB_ASSERT_OK_AND_ASSIGN(children, dut_->ClaimTasks(10));
  std::vector<uint64_t> masks;
  for (const CheckTask& t : children)
    masks.push_back(t.mask);
  EXPECT_EQ(masks, (std::vector<uint64_t>{x, w, y}));
}

// Two plans of one geometry published in one batch go in by mask across both plans, the order
// every writer of tasks keeps: a writer that inserts their masks in that order meanwhile waits
// for none of the batch's rows. (By plan, then mask, the batch held mask 4 while it waited for
// mask 2, and the two writers waited for each other.)
TEST_F(PostgresStoreTest, APublicationOfTwoPlansOfOneGeometryKeepsTheLockOrder) {
  const std::string key(64, 'p');
  DB_ASSERT_OK_AND_ASSIGN(holder, pg::Connection::Connect(location_));
  DB_ASSERT_OK(holder.Run("SET lock_timeout = '500ms'"));
  DB_ASSERT_OK(holder.Run("BEGIN"));
  const std::string insert =
      "INSERT INTO tasks (check_key, mask, job_id, scene_id, request_json, created_at_ms) "
      "VALUES ($1, $2, 'job9', 's1', '{}', 0) ON CONFLICT (check_key, mask) DO NOTHING";
  DB_ASSERT_OK(holder.Run(insert, key, int64_t{0b010}));
  Result<void> published;
  std::thread writer([&] {
    published = dut_->PublishTasks({CheckTask{key, 0b001, "job1", "s1", "{}", 0},
                                    CheckTask{key, 0b100, "job1", "s1", "{}", 0},
                                    CheckTask{key, 0b010, "job2", "s1", "{}", 0}});
  });
  bool waits = false;
  for (int i = 0; i < 1000 && !waits; ++i) {
    waits = Raw("SELECT count(*) FROM pg_stat_activity WHERE wait_event_type = 'Lock'") == "1";
    if (!waits) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  // The batch waits for mask 2 and holds mask 1 only.
  const auto after = holder.Run(insert, key, int64_t{0b100});
  DB_ASSERT_OK(holder.Run("ROLLBACK"));
  writer.join();
  EXPECT_TRUE(waits);
  EXPECT_TRUE(after) << after.error().ToString();
  EXPECT_TRUE(published) << published.error().ToString();
  DB_ASSERT_OK_AND_ASSIGN(claimed, dut_->ClaimTasks(10));
  std::vector<std::pair<uint64_t, std::string>> got;
  for (const CheckTask& t : claimed)
    got.emplace_back(t.mask, t.job_id);
  // Each plan's first turn, then job1's second.
  EXPECT_EQ(got, (std::vector<std::pair<uint64_t, std::string>>{
                     {0b001, "job1"}, {0b010, "job2"}, {0b100, "job1"}}));
}

// A child whose outcome is known (remembered, or the ended task of another plan, still in the
// table) is not published: its outcome is told with its parent's, for the plan that awaits it
// as published by the worker and may not know it.
TEST_F(PostgresStoreTest, ChildrenKnownAlreadyAreToldWithTheirParent) {
  std::unique_ptr<Store> other = Other();
  ASSERT_TRUE(other);
  const std::string key(64, 'n');
  const uint64_t subscription = other->SubscribeTaskOutcomes(key);
  DB_ASSERT_OK(dut_->PutVerdicts(key, {StoredVerdict{0b110, Verdict::kUnstable, true}}));
  DB_ASSERT_OK(dut_->PublishTasks({CheckTask{key, 0b101, "job0", "s1", "{}", 0},
                                   CheckTask{key, 0b111, "job1", "s1", "{}", 0}}));
  DB_ASSERT_OK_AND_ASSIGN(claimed, dut_->ClaimTasks(2));
  ASSERT_EQ(claimed.size(), 2u);
  DB_ASSERT_OK(dut_->CompleteTasks({TaskOutcome{key, 0b101, Verdict::kStable, false, "", 1}}));
  TaskOutcome parent{key, 0b111, Verdict::kStable, false, "", 1};
  parent.with_children = true;
  DB_ASSERT_OK(dut_->CompleteTasks({parent}));
  // 101's own end, then 111 with its known children 101 and 110.
  const std::vector<TaskOutcome> told = Told(*other, subscription, 4);
  ASSERT_EQ(told.size(), 4u);
  EXPECT_EQ(told[0].mask, 0b101u);
  EXPECT_EQ(told[1].mask, 0b111u);
  EXPECT_TRUE(told[1].with_children);
  EXPECT_EQ(told[2].mask, 0b101u);
  EXPECT_EQ(told[2].verdict, Verdict::kStable);
  EXPECT_FALSE(told[2].with_children);
  EXPECT_EQ(told[3].mask, 0b110u);
  EXPECT_EQ(told[3].verdict, Verdict::kUnstable);
  EXPECT_TRUE(told[3].decided_by_statics);
  // Only the new child went out.
  DB_ASSERT_OK_AND_ASSIGN(children, other->ClaimTasks(10));
  ASSERT_EQ(children.size(), 1u);
  EXPECT_EQ(children[0].mask, 0b011u);
}

// A worker that tells it is hungry wakes the other workers' WaitForHunger, not its own.
TEST_F(PostgresStoreTest, HungerIsToldToTheOtherWorkers) {
  std::unique_ptr<Store> other = Other();
  ASSERT_TRUE(other);
  ASSERT_NE(other->worker_id(), dut_->worker_id());
  uint64_t jobs = 0;
  (void)other->WaitForJobChange(&jobs, 2000);  // settle: its listener is connected
  uint64_t mine = 0, theirs = 0;
  (void)dut_->WaitForHunger(&mine, 0);
  (void)other->WaitForHunger(&theirs, 0);
  DB_ASSERT_OK(other->TellHungry());
  EXPECT_TRUE(dut_->WaitForHunger(&mine, 5000));
  EXPECT_FALSE(other->WaitForHunger(&theirs, 300));  // its own
  DB_ASSERT_OK(dut_->TellHungry());
  EXPECT_TRUE(other->WaitForHunger(&theirs, 5000));
  EXPECT_FALSE(dut_->WaitForHunger(&mine, 300));
}

// Ids are 32 lower-case hex characters and do not repeat.
TEST(NewId, RandomHex) {
  std::set<std::string> ids;
  for (int i = 0; i < 1000; ++i) {
    const std::string id = NewId();
    ASSERT_EQ(id.size(), 32u);
    EXPECT_EQ(id.find_first_not_of("0123456789abcdef"), std::string::npos) << id;
    ids.insert(id);
  }
  EXPECT_EQ(ids.size(), 1000u);
  EXPECT_GT(NowMs(), int64_t{1'600'000'000'000});
}

// Job state names round-trip; anything else is nullopt.
TEST(JobStateName, RoundTrip) {
  for (JobState state : {JobState::kQueued, JobState::kRunning, JobState::kSucceeded,
                         JobState::kFailed, JobState::kCancelled, JobState::kTruncated}) {
    EXPECT_EQ(ParseJobState(JobStateName(state)), state);
  }
  EXPECT_FALSE(ParseJobState("done"));
  EXPECT_FALSE(IsFinal(JobState::kRunning));
  EXPECT_TRUE(IsFinal(JobState::kTruncated));
}

}  // namespace
}  // namespace dismantle::db
