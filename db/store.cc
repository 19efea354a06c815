#include "db/store.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <limits>
#include <mutex>
#include <random>
#include <system_error>
#include <thread>
#include <type_traits>
#include <utility>

#include <sys/file.h>
#include <sys/random.h>
#include <sys/statvfs.h>

#include "db/codec.h"
#include "db/schema.h"
#include "db/sqlite_handle.h"

namespace dismantle::db {
namespace {

constexpr int kMaxReaderConnections = 64;
constexpr int64_t kJournalSizeLimitBytes = int64_t{64} << 20;

std::string ErrnoMessage(int err) {
  return std::error_code(err, std::generic_category()).message();
}

// An exclusive flock(2) on "<db>.lock", held while the Store lives. flock locks belong to the
// open file description, so a second open in this process conflicts too, and the kernel drops
// the lock when the process dies, even by SIGKILL.
class FileLock {
 public:
  static Result<FileLock> Acquire(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) {
      const int err = errno;
      return Fail(ErrorCode::kUnavailable,
                  "cannot open lock file " + path + ": " + ErrnoMessage(err));
    }
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      // The holder wrote its pid into the file; best effort, for the message only.
      char holder[32] = {};
      const ssize_t n = ::pread(fd, holder, sizeof(holder) - 1, 0);
      ::close(fd);
      std::string pid = n > 0 ? std::string(holder, static_cast<size_t>(n)) : std::string();
      while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' '))
        pid.pop_back();
      if (err == EWOULDBLOCK) {
        return Fail(ErrorCode::kFailedPrecondition,
                    "the database is in use by another process" +
                        (pid.empty() ? std::string() : " (pid " + pid + ")") + ": lock file " +
                        path + " is held");
      }
      return Fail(ErrorCode::kUnavailable, "cannot lock " + path + ": " + ErrnoMessage(err));
    }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) < 0) {
      // The lock is held; the pid is only informative.
    }
    return FileLock(fd);
  }

  FileLock(FileLock&& other) noexcept : fd_(std::exchange(other.fd_, -1)) {}
  FileLock& operator=(FileLock&&) = delete;
  FileLock(const FileLock&) = delete;
  ~FileLock() {
    if (fd_ >= 0) ::close(fd_);
  }

 private:
  explicit FileLock(int fd) : fd_(fd) {}
  int fd_ = -1;
};

// Read-only connections, lent to one thread at a time.
class ReaderPool {
 public:
  class Lease {
   public:
    Lease(ReaderPool* pool, sqlite3* db) : pool_(pool), db_(db) {}
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    ~Lease() { pool_->Return(db_); }
    sqlite3* get() const { return db_; }

   private:
    ReaderPool* pool_;
    sqlite3* db_;
  };

  void Add(ConnectionPtr db) {
    free_.push_back(db.get());
    all_.push_back(std::move(db));
  }

  Lease Acquire() {
    std::unique_lock lock(mutex_);
    available_.wait(lock, [this] {
      return !free_.empty();
    });
    sqlite3* db = free_.back();
    free_.pop_back();
    return Lease(this, db);
  }

 private:
  void Return(sqlite3* db) {
    {
      std::lock_guard lock(mutex_);
      free_.push_back(db);
    }
    available_.notify_one();
  }

  std::mutex mutex_;
  std::condition_variable available_;
  std::vector<sqlite3*> free_;
  std::vector<ConnectionPtr> all_;
};

enum class Sync { kFull, kNormal };

// Propagates an error from a Result<void> or Result<T> expression out of a Result-returning
// function.
#define DISMANTLE_DB_TRY(expr)                                     \
  do {                                                             \
    if (auto dismantle_db_try_ = (expr); !dismantle_db_try_) {     \
      return tl::unexpected(std::move(dismantle_db_try_).error()); \
    }                                                              \
  } while (false)

// Prepares `sql` and binds `args`, or returns the error.
template <class... Args>
Result<Statement> Query(sqlite3* db, std::string_view sql, const Args&... args) {
  Result<Statement> stmt = Statement::Prepare(db, sql);
  if (!stmt) return stmt;
  if (Result<void> bound = stmt->Bind(args...); !bound) return tl::unexpected(bound.error());
  return stmt;
}

// Runs a statement that returns no rows; returns the number of rows changed.
template <class... Args>
Result<int> Change(sqlite3* db, std::string_view sql, const Args&... args) {
  Result<Statement> stmt = Query(db, sql, args...);
  if (!stmt) return tl::unexpected(stmt.error());
  DISMANTLE_DB_TRY(stmt->Run());
  return sqlite3_changes(db);
}

// True if `sql` (with `args`) returns a row.
template <class... Args>
Result<bool> Exists(sqlite3* db, std::string_view sql, const Args&... args) {
  Result<Statement> stmt = Query(db, sql, args...);
  if (!stmt) return tl::unexpected(stmt.error());
  return stmt->Step();
}

// A single integer from a one-row query.
template <class... Args>
Result<int64_t> ScalarInt(sqlite3* db, std::string_view sql, const Args&... args) {
  Result<Statement> stmt = Query(db, sql, args...);
  if (!stmt) return tl::unexpected(stmt.error());
  Result<bool> row = stmt->Step();
  if (!row) return tl::unexpected(row.error());
  if (!*row) return Fail(ErrorCode::kInternal, "no row for: " + std::string(sql));
  return stmt->Int64(0);
}

constexpr const char* kJobColumns =
    "id, kind, scene_id, graph_id, state, request_json, progress_json, summary_json, "
    "result_json, error_json, idempotency_key, request_hash, attempts, created_at_ms, "
    "started_at_ms, finished_at_ms, cancel_requested, owner";

Result<JobRecord> ReadJob(const Statement& row) {
  JobRecord job;
  job.id = row.Text(0);
  job.kind = row.Text(1);
  job.scene_id = row.Text(2);
  job.graph_id = row.Text(3);
  const std::string state = row.Text(4);
  const std::optional<JobState> parsed = ParseJobState(state);
  if (!parsed) return Fail(ErrorCode::kInternal, "job " + job.id + " has unknown state " + state);
  job.state = *parsed;
  job.request_json = row.Text(5);
  job.progress_json = row.Text(6);
  job.summary_json = row.Text(7);
  job.result_json = row.Text(8);
  job.error_json = row.Text(9);
  job.idempotency_key = row.Text(10);
  job.request_hash = row.Text(11);
  job.attempts = row.Int(12);
  job.created_at_ms = row.Int64(13);
  job.started_at_ms = row.Int64(14);
  job.finished_at_ms = row.Int64(15);
  job.cancel_requested = row.Int64(16) != 0;
  job.owner = row.Text(17);
  return job;
}

// The job `id` on `db`, nullopt if there is none.
Result<std::optional<JobRecord>> LoadJob(sqlite3* db, const std::string& id) {
  Result<Statement> stmt =
      Query(db, std::string("SELECT ") + kJobColumns + " FROM jobs WHERE id = ?", id);
  if (!stmt) return tl::unexpected(stmt.error());
  Result<bool> row = stmt->Step();
  if (!row) return tl::unexpected(row.error());
  if (!*row) return std::optional<JobRecord>();
  Result<JobRecord> job = ReadJob(*stmt);
  if (!job) return tl::unexpected(job.error());
  return std::optional<JobRecord>(std::move(*job));
}

Result<JobRecord> LoadExistingJob(sqlite3* db, const std::string& id) {
  Result<std::optional<JobRecord>> job = LoadJob(db, id);
  if (!job) return tl::unexpected(job.error());
  if (!*job) return Fail(ErrorCode::kNotFound, "job " + id + " not found");
  return std::move(**job);
}

// Reads the rows of a keyset listing (newest first) that `stmt` returns, at most page_size + 1,
// and makes the page: the extra row only says that a next page exists.
template <class T, class ReadRow>
Result<Page<T>> CollectPage(Statement& stmt, int page_size, char listing, ReadRow read_row) {
  Page<T> page;
  for (;;) {
    Result<bool> row = stmt.Step();
    if (!row) return tl::unexpected(row.error());
    if (!*row) break;
    if (static_cast<int>(page.items.size()) == page_size) {
      const T& last = page.items.back();
      page.next_page_token = EncodePageToken(listing, PageKey{last.created_at_ms, last.id});
      break;
    }
    Result<T> item = read_row(stmt);
    if (!item) return tl::unexpected(item.error());
    page.items.push_back(std::move(*item));
  }
  return page;
}

// The keyset start of a listing: after the token's item, or before everything.
Result<PageKey> StartKey(char listing, const std::string& page_token) {
  if (page_token.empty()) return PageKey{std::numeric_limits<int64_t>::max(), ""};
  return DecodePageToken(listing, page_token);
}

Result<void> InsertGraph(sqlite3* db, const GraphRecord& graph) {
  const std::string nodes = EncodeGraphNodes(graph.nodes);
  Result<int> inserted = Change(
      db,
      "INSERT INTO graphs (id, scene_id, job_id, root, node_count, created_at_ms, summary_json, "
      "nodes) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
      graph.id, graph.scene_id, TextOrNull{graph.job_id}, static_cast<int64_t>(graph.root),
      static_cast<int64_t>(graph.nodes.size()), graph.created_at_ms, graph.summary_json,
      Blob{nodes});
  if (!inserted) return tl::unexpected(inserted.error());
  return {};
}

class SqliteStore final : public Store {
 public:
  SqliteStore(StoreOptions options, FileLock lock, ConnectionPtr writer, int version,
              std::string folder)
      : options_(std::move(options)),
        lock_(std::move(lock)),
        writer_(std::move(writer)),
        schema_version_(version),
        folder_(std::move(folder)) {}

  void AddReader(ConnectionPtr reader) { readers_.Add(std::move(reader)); }

  int schema_version() const override { return schema_version_; }
  const char* engine() const override { return "sqlite"; }
  bool shared() const override { return false; }

  Result<void> Ping() override {
    return Read([](sqlite3* db) -> Result<void> {
      Result<int64_t> one = ScalarInt(db, "SELECT 1");
      if (!one) return tl::unexpected(one.error());
      return {};
    });
  }

  Result<std::vector<std::string>> RenewLeases(const std::vector<std::string>&) override {
    // One process per database (the lock file): nobody else can take its jobs.
    return std::vector<std::string>();
  }

  bool WaitForJobChange(uint64_t* seen, int timeout_ms) override {
    (void)seen;
    std::this_thread::sleep_for(std::chrono::milliseconds(std::max(0, timeout_ms)));
    return false;
  }
  bool WaitForQueuedJob(uint64_t* seen, int timeout_ms) override {
    return WaitForJobChange(seen, timeout_ms);
  }

  // One process: its plans run their checks on its own threads; no task table.
  Result<void> PublishTasks(const std::vector<CheckTask>&) override { return NoTasks(); }
  Result<std::vector<CheckTask>> ClaimTasks(int, int, int) override { return NoTasks(); }
  Result<void> RenewTaskLeases(const std::vector<CheckTask>&) override { return NoTasks(); }
  Result<void> ReleaseTasks(const std::vector<CheckTask>&) override { return NoTasks(); }
  Result<void> CompleteTasks(const std::vector<TaskOutcome>&) override { return NoTasks(); }
  Result<std::vector<TaskOutcome>> EndedTasks(const std::string&,
                                              const std::vector<uint64_t>&) override {
    return NoTasks();
  }
  Result<void> DeleteTasks(const std::string&) override { return {}; }
  Result<TaskCounts> CountTasks() override { return TaskCounts{}; }
  bool WaitForTaskChange(uint64_t* seen, int timeout_ms) override {
    return WaitForJobChange(seen, timeout_ms);
  }
  const std::string& worker_id() const override { return worker_id_; }

  Result<void> NameCheckKey(const std::string& scene_id, const std::string& check_key) override {
    return Write(Sync::kNormal, [&](sqlite3* db) -> Result<void> {
      Result<bool> scene = Exists(db, "SELECT 1 FROM scenes WHERE id = ?", scene_id);
      if (!scene) return tl::unexpected(scene.error());
      if (!*scene) return Fail(ErrorCode::kNotFound, "scene " + scene_id + " not found");
      DISMANTLE_DB_TRY(Change(db,
                              "INSERT INTO scene_checks (scene_id, check_key) VALUES (?, ?) "
                              "ON CONFLICT DO NOTHING",
                              scene_id, check_key));
      return Result<void>();
    });
  }

  Result<std::vector<StoredVerdict>> GetVerdicts(const std::string& check_key) override {
    return Read([&](sqlite3* db) -> Result<std::vector<StoredVerdict>> {
      Result<Statement> stmt =
          Query(db, "SELECT mask, verdict, statics FROM verdicts WHERE check_key = ?", check_key);
      if (!stmt) return tl::unexpected(stmt.error());
      std::vector<StoredVerdict> out;
      for (;;) {
        Result<bool> row = stmt->Step();
        if (!row) return tl::unexpected(row.error());
        if (!*row) break;
        Result<Verdict> verdict = DecodeVerdict(stmt->Int(1));
        if (!verdict) return tl::unexpected(verdict.error());
        out.push_back(
            StoredVerdict{static_cast<uint64_t>(stmt->Int64(0)), *verdict, stmt->Int64(2) != 0});
      }
      return out;
    });
  }

  Result<void> PutVerdicts(const std::string& check_key,
                           const std::vector<StoredVerdict>& verdicts) override {
    const int64_t now = Now();
    return Write(Sync::kNormal, [&](sqlite3* db) -> Result<void> {
      for (const StoredVerdict& v : verdicts) {
        if (v.verdict == Verdict::kUndecided) continue;
        DISMANTLE_DB_TRY(Change(db,
                                "INSERT INTO verdicts (check_key, mask, verdict, statics, "
                                "created_at_ms) VALUES (?, ?, ?, ?, ?) "
                                "ON CONFLICT (check_key, mask) DO NOTHING",
                                check_key, static_cast<int64_t>(v.mask), EncodeVerdict(v.verdict),
                                v.decided_by_statics ? 1 : 0, now));
      }
      return Result<void>();
    });
  }

  Result<std::string> IntegrityCheck() override {
    return Read([](sqlite3* db) -> Result<std::string> {
      Result<Statement> stmt = Statement::Prepare(db, "PRAGMA integrity_check");
      if (!stmt) return tl::unexpected(stmt.error());
      std::string out;
      for (;;) {
        Result<bool> row = stmt->Step();
        if (!row) return tl::unexpected(row.error());
        if (!*row) break;
        if (!out.empty()) out += "\n";
        out += stmt->Text(0);
      }
      return out;
    });
  }

  Result<RecoveryReport> RecoverJobs(const std::string& lost_error_json) override {
    const int64_t now = Now();
    return Write(Sync::kFull, [&](sqlite3* db) -> Result<RecoveryReport> {
      RecoveryReport report;
      Result<int> cancelled = Change(db,
                                     "UPDATE jobs SET state = 'cancelled', finished_at_ms = ? "
                                     "WHERE state = 'running' AND cancel_requested = 1",
                                     now);
      if (!cancelled) return tl::unexpected(cancelled.error());
      Result<int> failed = Change(db,
                                  "UPDATE jobs SET state = 'failed', error_json = ?, "
                                  "finished_at_ms = ? WHERE state = 'running' AND attempts >= ?",
                                  lost_error_json, now, options_.max_attempts);
      if (!failed) return tl::unexpected(failed.error());
      Result<int> requeued = Change(db, "UPDATE jobs SET state = 'queued' WHERE state = 'running'");
      if (!requeued) return tl::unexpected(requeued.error());
      report.cancelled = *cancelled;
      report.failed = *failed;
      report.requeued = *requeued;
      return report;
    });
  }

  Result<bool> PutMesh(const MeshRecord& mesh) override {
    const int64_t created = mesh.created_at_ms != 0 ? mesh.created_at_ms : Now();
    return Write(Sync::kFull, [&](sqlite3* db) -> Result<bool> {
      Result<int> inserted = Change(
          db,
          "INSERT INTO meshes (id, format, triangles, volume, watertight, created_at_ms, data) "
          "VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT (id) DO NOTHING",
          mesh.id, mesh.format, mesh.triangles, mesh.volume, mesh.watertight ? 1 : 0, created,
          Blob{mesh.data});
      if (!inserted) return tl::unexpected(inserted.error());
      return *inserted == 1;
    });
  }

  Result<MeshRecord> GetMesh(const std::string& id) override {
    return Read([&](sqlite3* db) -> Result<MeshRecord> {
      Result<Statement> stmt = Query(db,
                                     "SELECT id, format, triangles, volume, watertight, "
                                     "created_at_ms, data FROM meshes WHERE id = ?",
                                     id);
      if (!stmt) return tl::unexpected(stmt.error());
      Result<bool> row = stmt->Step();
      if (!row) return tl::unexpected(row.error());
      if (!*row) return Fail(ErrorCode::kNotFound, "mesh " + id + " not found");
      MeshRecord mesh;
      mesh.id = stmt->Text(0);
      mesh.format = stmt->Text(1);
      mesh.triangles = stmt->Int64(2);
      mesh.volume = stmt->Double(3);
      mesh.watertight = stmt->Int64(4) != 0;
      mesh.created_at_ms = stmt->Int64(5);
      mesh.data = stmt->BlobBytes(6);
      return mesh;
    });
  }

  Result<bool> PutScene(const SceneRecord& scene) override {
    const int64_t created = scene.created_at_ms != 0 ? scene.created_at_ms : Now();
    return Write(Sync::kFull, [&](sqlite3* db) -> Result<bool> {
      Result<int> inserted = Change(db,
                                    "INSERT INTO scenes (id, name, bodies, created_at_ms, json) "
                                    "VALUES (?, ?, ?, ?, ?)",
                                    scene.id, scene.name, scene.bodies, created, scene.json);
      if (!inserted) return tl::unexpected(inserted.error());
      for (const std::string& mesh : scene.mesh_ids) {
        Result<int> named =
            Change(db, "INSERT OR IGNORE INTO scene_meshes (scene_id, mesh_id) VALUES (?, ?)",
                   scene.id, mesh);
        if (!named) return tl::unexpected(named.error());
      }
      return true;
    });
  }

  Result<SceneRecord> GetScene(const std::string& id) override {
    return Read([&](sqlite3* db) -> Result<SceneRecord> {
      Result<Statement> stmt =
          Query(db, "SELECT id, name, bodies, created_at_ms, json FROM scenes WHERE id = ?", id);
      if (!stmt) return tl::unexpected(stmt.error());
      Result<bool> row = stmt->Step();
      if (!row) return tl::unexpected(row.error());
      if (!*row) return Fail(ErrorCode::kNotFound, "scene " + id + " not found");
      return SceneRecord{stmt->Text(0), stmt->Text(1),  stmt->Int(2),
                         stmt->Text(4), stmt->Int64(3), {}};
    });
  }

  Result<Page<SceneRecord>> ListScenes(int page_size, const std::string& page_token) override {
    Result<PageKey> start = StartKey('s', page_token);
    if (!start) return tl::unexpected(start.error());
    const int size = ClampPageSize(page_size);
    return Read([&](sqlite3* db) -> Result<Page<SceneRecord>> {
      Result<Statement> stmt = Query(db,
                                     "SELECT id, name, bodies, created_at_ms FROM scenes "
                                     "WHERE (created_at_ms, id) < (?, ?) "
                                     "ORDER BY created_at_ms DESC, id DESC LIMIT ?",
                                     start->created_at_ms, start->id, size + 1);
      if (!stmt) return tl::unexpected(stmt.error());
      return CollectPage<SceneRecord>(*stmt, size, 's', [](const Statement& row) {
        return Result<SceneRecord>(
            SceneRecord{row.Text(0), row.Text(1), row.Int(2), "", row.Int64(3), {}});
      });
    });
  }

  Result<bool> DeleteScene(const std::string& id) override {
    return Write(Sync::kFull, [&](sqlite3* db) -> Result<bool> {
      Result<bool> exists = Exists(db, "SELECT 1 FROM scenes WHERE id = ?", id);
      if (!exists) return tl::unexpected(exists.error());
      if (!*exists) return Fail(ErrorCode::kNotFound, "scene " + id + " not found");
      Result<int64_t> live = ScalarInt(db,
                                       "SELECT count(*) FROM jobs WHERE scene_id = ? "
                                       "AND state IN ('queued', 'running')",
                                       id);
      if (!live) return tl::unexpected(live.error());
      if (*live > 0) {
        return Fail(ErrorCode::kFailedPrecondition,
                    "scene " + id + " has " + std::to_string(*live) +
                        " queued or running job(s); cancel them first");
      }
      auto names = [&](const char* sql) -> Result<std::vector<std::string>> {
        Result<Statement> named = Query(db, sql, id);
        if (!named) return tl::unexpected(named.error());
        std::vector<std::string> out;
        for (;;) {
          Result<bool> row = named->Step();
          if (!row) return tl::unexpected(row.error());
          if (!*row) break;
          out.push_back(named->Text(0));
        }
        return out;
      };
      Result<std::vector<std::string>> meshes =
          names("SELECT mesh_id FROM scene_meshes WHERE scene_id = ?");
      if (!meshes) return tl::unexpected(meshes.error());
      Result<std::vector<std::string>> keys =
          names("SELECT check_key FROM scene_checks WHERE scene_id = ?");
      if (!keys) return tl::unexpected(keys.error());
      // Demonstrations, jobs, graphs and the scene's mesh names go with it (ON DELETE CASCADE).
      Result<int> deleted = Change(db, "DELETE FROM scenes WHERE id = ?", id);
      if (!deleted) return tl::unexpected(deleted.error());
      // So do the meshes and the remembered verdicts no other scene names.
      auto drop_unnamed = [&](const std::vector<std::string>& ids,
                              const char* sql) -> Result<void> {
        for (const std::string& name : ids) {
          Result<int> gone = Change(db, sql, name, name);
          if (!gone) return tl::unexpected(gone.error());
        }
        return {};
      };
      DISMANTLE_DB_TRY(drop_unnamed(*meshes,
                                    "DELETE FROM meshes WHERE id = ? AND NOT EXISTS "
                                    "(SELECT 1 FROM scene_meshes WHERE mesh_id = ?)"));
      DISMANTLE_DB_TRY(drop_unnamed(*keys,
                                    "DELETE FROM verdicts WHERE check_key = ? AND NOT EXISTS "
                                    "(SELECT 1 FROM scene_checks WHERE check_key = ?)"));
      return true;
    });
  }

  Result<bool> PutDemonstration(const DemonstrationRecord& demo) override {
    const int64_t created = demo.created_at_ms != 0 ? demo.created_at_ms : Now();
    const std::string order = EncodeOrder(demo.order);
    return Write(Sync::kFull, [&](sqlite3* db) -> Result<bool> {
      Result<bool> scene = Exists(db, "SELECT 1 FROM scenes WHERE id = ?", demo.scene_id);
      if (!scene) return tl::unexpected(scene.error());
      if (!*scene) return Fail(ErrorCode::kNotFound, "scene " + demo.scene_id + " not found");
      Result<int> inserted = Change(db,
                                    "INSERT INTO demonstrations (id, scene_id, created_at_ms, "
                                    "body_order) VALUES (?, ?, ?, ?)",
                                    demo.id, demo.scene_id, created, Blob{order});
      if (!inserted) return tl::unexpected(inserted.error());
      return true;
    });
  }

  Result<std::vector<DemonstrationRecord>> ListDemonstrations(
      const std::string& scene_id) override {
    return Read([&](sqlite3* db) -> Result<std::vector<DemonstrationRecord>> {
      // One read transaction: the scene check and the rows see the same snapshot.
      DISMANTLE_DB_TRY(Exec(db, "BEGIN"));
      Result<std::vector<DemonstrationRecord>> out =
          [&]() -> Result<std::vector<DemonstrationRecord>> {
        Result<bool> scene = Exists(db, "SELECT 1 FROM scenes WHERE id = ?", scene_id);
        if (!scene) return tl::unexpected(scene.error());
        if (!*scene) return Fail(ErrorCode::kNotFound, "scene " + scene_id + " not found");
        Result<Statement> stmt = Query(db,
                                       "SELECT id, scene_id, created_at_ms, body_order "
                                       "FROM demonstrations WHERE scene_id = ? "
                                       "ORDER BY created_at_ms, rowid",
                                       scene_id);
        if (!stmt) return tl::unexpected(stmt.error());
        std::vector<DemonstrationRecord> demos;
        for (;;) {
          Result<bool> row = stmt->Step();
          if (!row) return tl::unexpected(row.error());
          if (!*row) break;
          Result<std::vector<int>> order = DecodeOrder(stmt->BlobBytes(3));
          if (!order) return tl::unexpected(order.error());
          demos.push_back(
              DemonstrationRecord{stmt->Text(0), stmt->Text(1), std::move(*order), stmt->Int64(2)});
        }
        return demos;
      }();
      (void)Exec(db, "COMMIT");
      return out;
    });
  }

  Result<bool> DeleteMesh(const std::string& id) override {
    return Write(Sync::kFull, [&](sqlite3* db) -> Result<bool> {
      Result<bool> exists = Exists(db, "SELECT 1 FROM meshes WHERE id = ?", id);
      if (!exists) return tl::unexpected(exists.error());
      if (!*exists) return Fail(ErrorCode::kNotFound, "mesh " + id + " not found");
      Result<int64_t> named =
          ScalarInt(db, "SELECT count(*) FROM scene_meshes WHERE mesh_id = ?", id);
      if (!named) return tl::unexpected(named.error());
      if (*named > 0) {
        return Fail(ErrorCode::kFailedPrecondition, "mesh " + id + " is named by " +
                                                        std::to_string(*named) +
                                                        " scene(s); delete them first");
      }
      Result<int> deleted = Change(db, "DELETE FROM meshes WHERE id = ?", id);
      if (!deleted) return tl::unexpected(deleted.error());
      return true;
    });
  }

  Result<JobRecord> EnqueueJob(const JobRecord& job, int max_live,
                               int max_live_per_owner) override {
    const JobRecord rec = QueuedJobRecord(job, Now());
    return Write(Sync::kFull, [&](sqlite3* db) -> Result<JobRecord> {
      if (!rec.idempotency_key.empty()) {
        Result<Statement> stmt =
            Query(db, std::string("SELECT ") + kJobColumns + " FROM jobs WHERE idempotency_key = ?",
                  rec.idempotency_key);
        if (!stmt) return tl::unexpected(stmt.error());
        Result<bool> row = stmt->Step();
        if (!row) return tl::unexpected(row.error());
        if (*row) return ReadJob(*stmt);
      }
      Result<bool> scene = Exists(db, "SELECT 1 FROM scenes WHERE id = ?", rec.scene_id);
      if (!scene) return tl::unexpected(scene.error());
      if (!*scene) return Fail(ErrorCode::kNotFound, "scene " + rec.scene_id + " not found");
      if (!rec.graph_id.empty()) {
        Result<bool> graph = Exists(db, "SELECT 1 FROM graphs WHERE id = ?", rec.graph_id);
        if (!graph) return tl::unexpected(graph.error());
        if (!*graph) return Fail(ErrorCode::kNotFound, "graph " + rec.graph_id + " not found");
      }
      if (max_live > 0) {
        Result<int64_t> live =
            ScalarInt(db, "SELECT count(*) FROM jobs WHERE state IN ('queued', 'running')");
        if (!live) return tl::unexpected(live.error());
        if (*live >= max_live) {
          return Fail(ErrorCode::kResourceExhausted,
                      std::to_string(*live) + " jobs are queued or running (limit " +
                          std::to_string(max_live) + "); retry later");
        }
      }
      if (max_live_per_owner > 0) {
        Result<int64_t> mine = ScalarInt(db,
                                         "SELECT count(*) FROM jobs WHERE owner = ? AND "
                                         "state IN ('queued', 'running')",
                                         rec.owner);
        if (!mine) return tl::unexpected(mine.error());
        if (*mine >= max_live_per_owner) {
          return Fail(ErrorCode::kResourceExhausted, "you have " + std::to_string(*mine) +
                                                         " jobs queued or running (limit " +
                                                         std::to_string(max_live_per_owner) +
                                                         " per client); retry when one has ended");
        }
      }
      Result<int> inserted =
          Change(db,
                 "INSERT INTO jobs (id, kind, scene_id, graph_id, state, "
                 "request_json, idempotency_key, request_hash, created_at_ms, owner) "
                 "VALUES (?, ?, ?, ?, 'queued', ?, ?, ?, ?, ?)",
                 rec.id, rec.kind, rec.scene_id, TextOrNull{rec.graph_id}, rec.request_json,
                 TextOrNull{rec.idempotency_key}, rec.request_hash, rec.created_at_ms, rec.owner);
      if (!inserted) return tl::unexpected(inserted.error());
      return rec;
    });
  }

  Result<JobRecord> GetJob(const std::string& id) override {
    return Read([&](sqlite3* db) {
      return LoadExistingJob(db, id);
    });
  }

  Result<Page<JobRecord>> ListJobs(const std::string& scene_id, int page_size,
                                   const std::string& page_token) override {
    Result<PageKey> start = StartKey('j', page_token);
    if (!start) return tl::unexpected(start.error());
    const int size = ClampPageSize(page_size);
    return Read([&](sqlite3* db) -> Result<Page<JobRecord>> {
      const std::string select = std::string("SELECT ") + kJobColumns + " FROM jobs WHERE ";
      const char* order = " ORDER BY created_at_ms DESC, id DESC LIMIT ?";
      Result<Statement> stmt =
          scene_id.empty()
              ? Query(db, select + "(created_at_ms, id) < (?, ?)" + order, start->created_at_ms,
                      start->id, size + 1)
              : Query(db, select + "scene_id = ? AND (created_at_ms, id) < (?, ?)" + order,
                      scene_id, start->created_at_ms, start->id, size + 1);
      if (!stmt) return tl::unexpected(stmt.error());
      return CollectPage<JobRecord>(*stmt, size, 'j', ReadJob);
    });
  }

  Result<std::optional<JobRecord>> ClaimNextJob() override {
    const int64_t now = Now();
    return Write(Sync::kFull, [&](sqlite3* db) -> Result<std::optional<JobRecord>> {
      // One owner's many long jobs do not keep the others' waiting: the owner with the fewest
      // running jobs goes first.
      Result<Statement> next = Query(db,
                                     "SELECT q.id FROM jobs q WHERE q.state = 'queued' "
                                     "ORDER BY (SELECT count(*) FROM jobs r WHERE r.state = "
                                     "'running' AND r.owner = q.owner), q.created_at_ms, q.rowid "
                                     "LIMIT 1");
      if (!next) return tl::unexpected(next.error());
      Result<bool> row = next->Step();
      if (!row) return tl::unexpected(row.error());
      if (!*row) return std::optional<JobRecord>();
      const std::string id = next->Text(0);
      Result<int> claimed = Change(db,
                                   "UPDATE jobs SET state = 'running', attempts = attempts + 1, "
                                   "started_at_ms = ? WHERE id = ?",
                                   now, id);
      if (!claimed) return tl::unexpected(claimed.error());
      return LoadJob(db, id);
    });
  }

  Result<bool> UpdateJobProgress(const std::string& id, const std::string& progress_json) override {
    // NORMAL: progress is rewritten every few seconds and can be recomputed; a later FULL
    // commit syncs these WAL frames too.
    return Write(Sync::kNormal, [&](sqlite3* db) -> Result<bool> {
      Result<int> updated =
          Change(db, "UPDATE jobs SET progress_json = ? WHERE id = ? AND state = 'running'",
                 progress_json, id);
      if (!updated) return tl::unexpected(updated.error());
      if (*updated == 1) return true;
      Result<bool> exists = Exists(db, "SELECT 1 FROM jobs WHERE id = ?", id);
      if (!exists) return tl::unexpected(exists.error());
      if (!*exists) return Fail(ErrorCode::kNotFound, "job " + id + " not found");
      return false;
    });
  }

  Result<bool> IsCancelRequested(const std::string& id) override {
    return Read([&](sqlite3* db) -> Result<bool> {
      Result<Statement> stmt = Query(db, "SELECT cancel_requested FROM jobs WHERE id = ?", id);
      if (!stmt) return tl::unexpected(stmt.error());
      Result<bool> row = stmt->Step();
      if (!row) return tl::unexpected(row.error());
      if (!*row) return Fail(ErrorCode::kNotFound, "job " + id + " not found");
      return stmt->Int64(0) != 0;
    });
  }

  Result<JobRecord> RequestCancel(const std::string& id) override {
    const int64_t now = Now();
    return Write(Sync::kFull, [&](sqlite3* db) -> Result<JobRecord> {
      Result<JobRecord> job = LoadExistingJob(db, id);
      if (!job) return job;
      if (job->state == JobState::kQueued) {
        DISMANTLE_DB_TRY(Change(db,
                                "UPDATE jobs SET state = 'cancelled', cancel_requested = 1, "
                                "finished_at_ms = ? WHERE id = ?",
                                now, id));
      } else if (job->state == JobState::kRunning) {
        DISMANTLE_DB_TRY(Change(db, "UPDATE jobs SET cancel_requested = 1 WHERE id = ?", id));
      } else {
        return job;
      }
      return LoadExistingJob(db, id);
    });
  }

  Result<bool> FinishJob(const std::string& id, JobState state, const std::string& summary_json,
                         const std::string& result_json, const std::string& error_json,
                         const std::optional<GraphRecord>& graph) override {
    if (!IsFinal(state)) {
      return Fail(ErrorCode::kInvalidArgument,
                  std::string("FinishJob needs a final state, not ") + JobStateName(state));
    }
    const int64_t now = Now();
    return Write(Sync::kFull, [&](sqlite3* db) -> Result<bool> {
      Result<JobRecord> job = LoadExistingJob(db, id);
      if (!job) return tl::unexpected(job.error());
      if (job->state != JobState::kRunning) {
        return Fail(ErrorCode::kFailedPrecondition,
                    "job " + id + " is " + JobStateName(job->state) + ", not running");
      }
      std::string graph_id = job->graph_id;
      if (graph) {
        GraphRecord stored = *graph;
        if (stored.id.empty()) stored.id = NewId();
        if (stored.scene_id.empty()) stored.scene_id = job->scene_id;
        if (stored.job_id.empty()) stored.job_id = id;
        if (stored.created_at_ms == 0) stored.created_at_ms = now;
        DISMANTLE_DB_TRY(InsertGraph(db, stored));
        graph_id = stored.id;
      }
      DISMANTLE_DB_TRY(Change(db,
                              "UPDATE jobs SET state = ?, summary_json = ?, result_json = ?, "
                              "error_json = ?, graph_id = ?, finished_at_ms = ? WHERE id = ?",
                              JobStateName(state), summary_json, result_json, error_json,
                              TextOrNull{graph_id}, now, id));
      return true;
    });
  }

  Result<bool> RequeueJob(const std::string& id) override {
    const int64_t now = Now();
    return Write(Sync::kFull, [&](sqlite3* db) -> Result<bool> {
      Result<JobRecord> job = LoadExistingJob(db, id);
      if (!job) return tl::unexpected(job.error());
      if (job->state != JobState::kRunning) {
        return Fail(ErrorCode::kFailedPrecondition,
                    "job " + id + " is " + JobStateName(job->state) + ", not running");
      }
      if (job->cancel_requested) {
        DISMANTLE_DB_TRY(Change(
            db, "UPDATE jobs SET state = 'cancelled', finished_at_ms = ? WHERE id = ?", now, id));
        return false;
      }
      // The attempt was given back, not lost: it does not count against max_attempts.
      DISMANTLE_DB_TRY(Change(
          db, "UPDATE jobs SET state = 'queued', attempts = max(attempts - 1, 0) WHERE id = ?",
          id));
      return true;
    });
  }

  Result<std::pair<int64_t, int64_t>> CountLiveJobs() override {
    return Read([](sqlite3* db) -> Result<std::pair<int64_t, int64_t>> {
      Result<Statement> stmt = Query(db,
                                     "SELECT coalesce(sum(state = 'queued'), 0), "
                                     "coalesce(sum(state = 'running'), 0) FROM jobs "
                                     "WHERE state IN ('queued', 'running')");
      if (!stmt) return tl::unexpected(stmt.error());
      Result<bool> row = stmt->Step();
      if (!row) return tl::unexpected(row.error());
      if (!*row) return Fail(ErrorCode::kInternal, "count of live jobs returned no row");
      return std::pair<int64_t, int64_t>(stmt->Int64(0), stmt->Int64(1));
    });
  }

  Result<GraphRecord> GetGraph(const std::string& id) override { return LoadGraph(id, true); }
  Result<GraphRecord> GetGraphSummary(const std::string& id) override {
    return LoadGraph(id, false);
  }

  Result<int64_t> AvailableBytes() override {
    struct statvfs fs {};
    if (statvfs(folder_.c_str(), &fs) != 0) {
      return Fail(ErrorCode::kUnavailable, "cannot read the free space of " + folder_);
    }
    int64_t room = static_cast<int64_t>(fs.f_bavail) * static_cast<int64_t>(fs.f_frsize);
    if (options_.max_bytes > 0) {
      Result<int64_t> used = Read([](sqlite3* db) -> Result<int64_t> {
        Result<Statement> stmt = Statement::Prepare(
            db, "SELECT page_count * page_size FROM pragma_page_count(), pragma_page_size()");
        if (!stmt) return tl::unexpected(stmt.error());
        Result<bool> row = stmt->Step();
        if (!row) return tl::unexpected(row.error());
        return *row ? stmt->Int64(0) : int64_t{0};
      });
      if (!used) return tl::unexpected(used.error());
      room = std::min(room, std::max<int64_t>(0, options_.max_bytes - *used));
    }
    return room;
  }

  Result<bool> CheckpointWal() override {
    std::lock_guard lock(writer_mutex_);
    Result<Statement> stmt = Statement::Prepare(writer_.get(), "PRAGMA wal_checkpoint(TRUNCATE)");
    if (!stmt) return tl::unexpected(stmt.error());
    Result<bool> row = stmt->Step();
    if (!row) return tl::unexpected(row.error());
    // The first column is 1 when a reader or writer kept the checkpoint from finishing.
    return *row && stmt->Int64(0) == 0;
  }

  Result<std::optional<StoredGeometry>> GetSceneGeometry(const std::string& scene_id,
                                                         const std::string& options_key) override {
    return Read([&](sqlite3* db) -> Result<std::optional<StoredGeometry>> {
      Result<Statement> stmt = Query(db,
                                     "SELECT format, data FROM scene_geometry "
                                     "WHERE scene_id = ? AND options_key = ?",
                                     scene_id, options_key);
      if (!stmt) return tl::unexpected(stmt.error());
      Result<bool> row = stmt->Step();
      if (!row) return tl::unexpected(row.error());
      if (!*row) return std::optional<StoredGeometry>();
      StoredGeometry geometry;
      geometry.format = stmt->Int64(0);
      geometry.data = stmt->BlobBytes(1);
      return std::optional<StoredGeometry>(std::move(geometry));
    });
  }

  Result<bool> PutSceneGeometry(const std::string& scene_id, const std::string& options_key,
                                const StoredGeometry& geometry) override {
    const int64_t created = Now();
    return Write(Sync::kNormal, [&](sqlite3* db) -> Result<bool> {
      Result<bool> scene = Exists(db, "SELECT 1 FROM scenes WHERE id = ?", scene_id);
      if (!scene) return tl::unexpected(scene.error());
      if (!*scene) return false;
      Result<int> changed =
          Change(db,
                 "INSERT INTO scene_geometry (scene_id, options_key, format, "
                 "created_at_ms, data) VALUES (?, ?, ?, ?, ?) "
                 "ON CONFLICT (scene_id, options_key) DO UPDATE SET "
                 "format = excluded.format, created_at_ms = "
                 "excluded.created_at_ms, data = excluded.data",
                 scene_id, options_key, geometry.format, created, Blob{geometry.data});
      if (!changed) return tl::unexpected(changed.error());
      return true;
    });
  }

 private:
  int64_t Now() const { return options_.now_ms ? options_.now_ms() : NowMs(); }

  // Runs `body(writer)` inside BEGIN IMMEDIATE ... COMMIT under the writer mutex; rolls back
  // if the body or the commit fails. `sync` is the durability of this commit.
  template <class Body>
  std::invoke_result_t<Body&, sqlite3*> Write(Sync sync, Body&& body) {
    using R = std::invoke_result_t<Body&, sqlite3*>;
    std::lock_guard lock(writer_mutex_);
    sqlite3* db = writer_.get();
    if (sync != writer_sync_) {
      DISMANTLE_DB_TRY(Exec(
          db, sync == Sync::kFull ? "PRAGMA synchronous = FULL" : "PRAGMA synchronous = NORMAL"));
      writer_sync_ = sync;
    }
    DISMANTLE_DB_TRY(Exec(db, "BEGIN IMMEDIATE"));
    R result = body(db);
    if (result) {
      if (Result<void> committed = Exec(db, "COMMIT"); !committed) {
        result = tl::unexpected(committed.error());
      }
    }
    if (!result && sqlite3_get_autocommit(db) == 0) (void)Exec(db, "ROLLBACK");
    return result;
  }

  // Runs `body(reader)` on a read-only connection of the pool.
  template <class Body>
  std::invoke_result_t<Body&, sqlite3*> Read(Body&& body) {
    ReaderPool::Lease lease = readers_.Acquire();
    return body(lease.get());
  }

  Result<GraphRecord> LoadGraph(const std::string& id, bool with_nodes) {
    return Read([&](sqlite3* db) -> Result<GraphRecord> {
      // Selecting the blob column last and only when wanted: a summary never reads its pages.
      Result<Statement> stmt =
          Query(db,
                with_nodes ? "SELECT id, scene_id, job_id, root, node_count, created_at_ms, "
                             "summary_json, nodes FROM graphs WHERE id = ?"
                           : "SELECT id, scene_id, job_id, root, node_count, created_at_ms, "
                             "summary_json FROM graphs WHERE id = ?",
                id);
      if (!stmt) return tl::unexpected(stmt.error());
      Result<bool> row = stmt->Step();
      if (!row) return tl::unexpected(row.error());
      if (!*row) return Fail(ErrorCode::kNotFound, "graph " + id + " not found");
      GraphRecord graph;
      graph.id = stmt->Text(0);
      graph.scene_id = stmt->Text(1);
      graph.job_id = stmt->Text(2);
      graph.root = static_cast<uint64_t>(stmt->Int64(3));
      graph.node_count = stmt->Int64(4);
      graph.created_at_ms = stmt->Int64(5);
      graph.summary_json = stmt->Text(6);
      if (with_nodes) {
        Result<std::vector<GraphNode>> nodes = DecodeGraphNodes(stmt->BlobBytes(7));
        if (!nodes) return tl::unexpected(nodes.error());
        if (static_cast<int64_t>(nodes->size()) != graph.node_count) {
          return Fail(ErrorCode::kInternal, "corrupt graph " + id + ": node count mismatch");
        }
        graph.nodes = std::move(*nodes);
      }
      return graph;
    });
  }

  static tl::unexpected<Error> NoTasks() {
    return Fail(ErrorCode::kUnimplemented,
                "check tasks need a shared store (PostgreSQL); SQLite runs a plan's checks on "
                "its own threads");
  }

  const StoreOptions options_;
  const std::string worker_id_ = options_.worker_id.empty() ? NewId() : options_.worker_id;
  // Declared first, destroyed last: the lock outlives every connection.
  FileLock lock_;
  std::mutex writer_mutex_;
  ConnectionPtr writer_;
  Sync writer_sync_ = Sync::kFull;
  ReaderPool readers_;
  const int schema_version_;
  const std::string folder_;  // the database's folder, for its file system's free space
};

// Pragmas every connection gets.
Result<void> ConfigureConnection(sqlite3* db, int busy_timeout_ms) {
  const int rc = sqlite3_busy_timeout(db, busy_timeout_ms);
  if (rc != SQLITE_OK) return tl::unexpected(SqliteError(db, rc, "busy_timeout"));
  // Defensive mode: no writes to the schema table or other ways to corrupt the file by SQL.
  sqlite3_db_config(db, SQLITE_DBCONFIG_DEFENSIVE, 1, nullptr);
  return {};
}

Result<std::string> PragmaText(sqlite3* db, const char* sql) {
  Result<Statement> stmt = Statement::Prepare(db, sql);
  if (!stmt) return tl::unexpected(stmt.error());
  Result<bool> row = stmt->Step();
  if (!row) return tl::unexpected(row.error());
  return *row ? stmt->Text(0) : std::string();
}

}  // namespace

const char* JobStateName(JobState state) {
  switch (state) {
    case JobState::kQueued: return "queued";
    case JobState::kRunning: return "running";
    case JobState::kSucceeded: return "succeeded";
    case JobState::kFailed: return "failed";
    case JobState::kCancelled: return "cancelled";
    case JobState::kTruncated: return "truncated";
  }
  return "unknown";
}

std::optional<JobState> ParseJobState(const std::string& name) {
  for (JobState state : {JobState::kQueued, JobState::kRunning, JobState::kSucceeded,
                         JobState::kFailed, JobState::kCancelled, JobState::kTruncated}) {
    if (name == JobStateName(state)) return state;
  }
  return std::nullopt;
}

Result<std::unique_ptr<Store>> Store::Open(const std::string& location,
                                           const StoreOptions& options) {
  if (location.rfind("postgresql://", 0) == 0 || location.rfind("postgres://", 0) == 0) {
    return OpenPostgres(location, options);
  }
  return OpenSqlite(location, options);
}

Result<std::unique_ptr<Store>> Store::OpenSqlite(const std::string& path,
                                                 const StoreOptions& options) {
  if (path.empty() || path == ":memory:" || path.front() == ':') {
    return Fail(ErrorCode::kInvalidArgument, "the store needs a file path, not '" + path + "'");
  }
  if (options.reader_connections < 1 || options.reader_connections > kMaxReaderConnections) {
    return Fail(ErrorCode::kInvalidArgument, "reader_connections must be in 1..64");
  }
  if (options.max_attempts < 1) {
    return Fail(ErrorCode::kInvalidArgument, "max_attempts must be at least 1");
  }
  if (options.busy_timeout_ms < 0) {
    return Fail(ErrorCode::kInvalidArgument, "busy_timeout_ms must not be negative");
  }
  if (sqlite3_threadsafe() == 0) {
    return Fail(ErrorCode::kInternal, "SQLite was built without thread support");
  }

  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(parent, ec);
    if (ec) {
      return Fail(ErrorCode::kUnavailable,
                  "cannot create folder " + parent.string() + ": " + ec.message());
    }
  }

  Result<FileLock> lock = FileLock::Acquire(path + ".lock");
  if (!lock) return tl::unexpected(lock.error());

  // Connections are used by one thread at a time (writer mutex, reader pool): NOMUTEX.
  Result<ConnectionPtr> writer =
      OpenConnection(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX);
  if (!writer) return tl::unexpected(writer.error());
  sqlite3* db = writer->get();
  DISMANTLE_DB_TRY(ConfigureConnection(db, options.busy_timeout_ms));
  DISMANTLE_DB_TRY(Exec(db, "PRAGMA foreign_keys = ON"));
  Result<std::string> foreign_keys = PragmaText(db, "PRAGMA foreign_keys");
  if (!foreign_keys) return tl::unexpected(foreign_keys.error());
  if (*foreign_keys != "1") {
    return Fail(ErrorCode::kInternal, "SQLite was built without foreign key support");
  }
  Result<std::string> journal = PragmaText(db, "PRAGMA journal_mode = WAL");
  if (!journal) return tl::unexpected(journal.error());
  if (*journal != "wal") {
    return Fail(ErrorCode::kUnavailable,
                "cannot use WAL for " + path + " (journal mode is '" + *journal + "')");
  }
  DISMANTLE_DB_TRY(Exec(db, "PRAGMA synchronous = FULL"));
  const std::string journal_limit =
      "PRAGMA journal_size_limit = " + std::to_string(kJournalSizeLimitBytes);
  DISMANTLE_DB_TRY(Exec(db, journal_limit.c_str()));

  Result<int> version = Migrate(db);
  if (!version) return tl::unexpected(version.error());
  if (options.max_bytes > 0) {
    // SQLite keeps max_page_count at least the current page count.
    Result<std::string> page = PragmaText(db, "PRAGMA page_size");
    if (!page) return tl::unexpected(page.error());
    const int64_t pages = options.max_bytes / std::max<int64_t>(1, std::stoll(*page));
    DISMANTLE_DB_TRY(Exec(db, ("PRAGMA max_page_count = " + std::to_string(pages)).c_str()));
  }

  const std::string folder =
      parent.empty() ? std::string(".") : std::filesystem::absolute(parent).string();
  auto store = std::make_unique<SqliteStore>(options, std::move(*lock), std::move(*writer),
                                             *version, folder);
  // Readers open after the migrations: they see the schema, and WAL's -shm file exists.
  for (int i = 0; i < options.reader_connections; ++i) {
    Result<ConnectionPtr> reader = OpenConnection(path, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX);
    if (!reader) return tl::unexpected(reader.error());
    DISMANTLE_DB_TRY(ConfigureConnection(reader->get(), options.busy_timeout_ms));
    DISMANTLE_DB_TRY(Exec(reader->get(), "PRAGMA query_only = ON"));
    store->AddReader(std::move(*reader));
  }
  return std::unique_ptr<Store>(std::move(store));
}

JobRecord QueuedJobRecord(const JobRecord& job, int64_t now_ms) {
  JobRecord rec;
  rec.id = job.id.empty() ? NewId() : job.id;
  rec.kind = job.kind.empty() ? "plan" : job.kind;
  rec.scene_id = job.scene_id;
  rec.graph_id = job.graph_id;
  rec.request_json = job.request_json;
  rec.idempotency_key = job.idempotency_key;
  rec.request_hash = job.request_hash;
  rec.owner = job.owner;
  rec.created_at_ms = job.created_at_ms != 0 ? job.created_at_ms : now_ms;
  return rec;
}

std::string NewId() {
  unsigned char bytes[16];
  size_t got = 0;
  while (got < sizeof(bytes)) {
    const ssize_t n = ::getrandom(bytes + got, sizeof(bytes) - got, 0);
    if (n > 0) {
      got += static_cast<size_t>(n);
    } else if (n < 0 && errno != EINTR) {
      break;
    }
  }
  if (got < sizeof(bytes)) {
    // getrandom unavailable (very old kernel): the library's non-deterministic source.
    std::random_device device;
    for (unsigned char& b : bytes)
      b = static_cast<unsigned char>(device());
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string id;
  id.reserve(32);
  for (unsigned char b : bytes) {
    id.push_back(kHex[b >> 4]);
    id.push_back(kHex[b & 0xf]);
  }
  return id;
}

int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace dismantle::db
