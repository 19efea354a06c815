#pragma once
// The store of the server: meshes, scenes, demonstrations, jobs, graphs and remembered
// stability verdicts. Documents (scenes, job requests, summaries) are stored as the JSON text
// the api/ layer made; graphs are stored compactly as packed masks. No JSON parsing and no HTTP
// here. Two implementations with the same semantics (one test suite runs against both):
//
// - SQLite (a file path): the embedded default for one machine. WAL, every write in BEGIN
//   IMMEDIATE, synchronous=FULL on the commits that accept a job. One process per database:
//   Open() takes an exclusive lock on "<path>.lock" and fails with kFailedPrecondition if another
//   process holds it.
// - PostgreSQL (a postgresql:// URL): shared by several servers and workers on any machine.
//   A running job belongs to the lease of the process that claimed it (StoreOptions::worker_id),
//   renewed with RenewLeases; a job whose lease ran out is claimed again by RecoverJobs. Writes
//   that change a job notify the other processes (LISTEN/NOTIFY, WaitForJobChange).
//
// Thread-safe: any method may be called from any thread.
//
// Conventions of every method: a record's `created_at_ms` of 0 means "now"; an empty `id` of a
// job or graph means "make one" (NewId); listings take `page_size` <= 0 as 50 and cap it at
// 1000; errors are Result values, never exceptions.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/common/error.h"
#include "core/common/verdict.h"
#include "core/graph/disassembly_graph.h"

namespace dismantle::db {

/// A mesh as uploaded: content-addressed by the SHA-256 of its bytes (lower-case hex).
struct MeshRecord {
  std::string id;      ///< sha256 hex of `data`
  std::string format;  ///< "obj" or "stl"
  std::string data;    ///< the uploaded bytes
  int64_t triangles = 0;
  double volume = 0.0;
  bool watertight = false;
  int64_t created_at_ms = 0;
};

/// A scene: the normalised JSON the server returns (with "id" inside).
struct SceneRecord {
  std::string id;
  std::string name;
  int bodies = 0;
  std::string json;  ///< the normalised scene document, as returned to clients
  int64_t created_at_ms = 0;
  /// The meshes the scene names (PutScene records them; other reads leave this empty).
  std::vector<std::string> mesh_ids;
};

/// A demonstration: body ids in assembly order.
struct DemonstrationRecord {
  std::string id;
  std::string scene_id;
  std::vector<int> order;
  int64_t created_at_ms = 0;
};

/// Job states. kQueued and kRunning are live; the others are final.
enum class JobState { kQueued, kRunning, kSucceeded, kFailed, kCancelled, kTruncated };
/// "queued", "running", "succeeded", "failed", "cancelled", "truncated".
const char* JobStateName(JobState state);
/// Parses a JobStateName; nullopt for anything else.
std::optional<JobState> ParseJobState(const std::string& name);
inline bool IsFinal(JobState s) {
  return s != JobState::kQueued && s != JobState::kRunning;
}

/// A job (a plan today, motions later). The JSON fields are documents made by api/.
struct JobRecord {
  std::string id;
  std::string kind = "plan";  ///< "plan" or "motion"
  std::string scene_id;
  std::string graph_id;  ///< for a motion job: its graph; for a finished plan: the graph made
  JobState state = JobState::kQueued;
  std::string request_json;     ///< the validated request, normalised
  std::string progress_json;    ///< last progress reported ("" if none)
  std::string summary_json;     ///< the summary when known ("" if none)
  std::string result_json;      ///< a job's result document other than a graph ("" if none)
  std::string error_json;       ///< a problem object when failed ("" if none)
  std::string idempotency_key;  ///< "" if none
  std::string request_hash;     ///< hash of the request body, to detect key reuse
  int attempts = 0;             ///< times a worker started it
  int64_t created_at_ms = 0;
  int64_t started_at_ms = 0;   ///< 0 if never started
  int64_t finished_at_ms = 0;  ///< 0 if not final
  bool cancel_requested = false;
  std::string owner;  ///< who queued it ("token:<name>", "addr:<ip>"; "" for older rows)
};

/// A stored graph: its nodes (mask + how decided) in insertion order, compactly.
struct GraphRecord {
  std::string id;
  std::string scene_id;
  std::string job_id;
  uint64_t root = 0;
  std::vector<GraphNode> nodes;
  std::string summary_json;
  int64_t created_at_ms = 0;
  /// Number of nodes: nodes.size() when the nodes are loaded, the stored count for a summary.
  int64_t node_count = 0;
};

/// A page of a listing; `next_page_token` is "" on the last page.
template <class T>
struct Page {
  std::vector<T> items;
  std::string next_page_token;
};

/// What recovery did at start-up.
struct RecoveryReport {
  int requeued = 0;   ///< running jobs put back in the queue
  int failed = 0;     ///< running jobs that had used every attempt, marked failed
  int cancelled = 0;  ///< running jobs whose cancel had been requested, marked cancelled
};

/// A scene's prepared geometry as bytes of some format (core/geometry/geometry_codec.h).
struct StoredGeometry {
  int64_t format = 0;
  std::string data;
};

/// One stability check of a plan, published for any worker to run (PostgreSQL only): the
/// configuration `mask` of the scene `scene_id` with the geometry and stability options of the
/// plan request `request_json`. Keyed by (check_key, mask): plans that need the same check
/// share one task.
struct CheckTask {
  std::string check_key;
  uint64_t mask = 0;
  std::string job_id;  ///< the plan that published it first
  std::string scene_id;
  std::string request_json;
  int attempts = 0;  ///< times a worker claimed it (set by ClaimTasks)
};

/// What a worker found for a task: a verdict, or `error` (the check failed; the plan fails).
struct TaskOutcome {
  std::string check_key;
  uint64_t mask = 0;
  Verdict verdict = Verdict::kUndecided;
  bool decided_by_statics = false;
  std::string error;     ///< "" when the check gave a verdict
  int64_t check_ms = 0;  ///< how long the check took, for the worker's counters
  /// A stable configuration of a plan that checks every child of a stable one (a graph plan
  /// without optimizations A, B and C): to CompleteTasks, its children (the mask without one
  /// of its bodies each) go out as tasks of the same plan in the same statement, but those
  /// with a task or a remembered verdict; the outcomes known of those (remembered, or of a
  /// task that ended) are told with it. From a notification: they did.
  bool with_children = false;
};

/// Tasks by state and worker ("" for queued ones), and each worker's totals (/metrics).
struct TaskCounts {
  struct Row {
    std::string state;
    std::string worker;
    int64_t count = 0;
  };
  std::vector<Row> tasks;
  struct Worker {
    std::string id;
    int64_t tasks_done = 0;
    int64_t check_ms = 0;
    int64_t last_seen_ms = 0;
  };
  std::vector<Worker> workers;
};

struct StoreOptions {
  int max_attempts = 3;        ///< a job started this many times and lost again is failed
  int busy_timeout_ms = 5000;  ///< SQLite busy timeout
  int reader_connections = 4;  ///< read-only connections for concurrent reads (1..64)
  /// The database may grow to this many bytes (writes beyond fail: kInsufficientStorage);
  /// 0 for no limit but the disk's.
  int64_t max_bytes = 0;
  /// The clock for timestamps the store sets itself (claims, finishes); NowMs when empty.
  std::function<int64_t()> now_ms;
  /// PostgreSQL: who holds the leases of the jobs this store claims ("" = a new random id), and
  /// for how long a lease lasts without renewal.
  std::string worker_id;
  int64_t lease_ms = 30000;
  /// PostgreSQL: each statement is planned once per connection (plan_cache_mode
  /// force_generic_plan) instead of for its parameters at first and whenever the planner
  /// prefers, and never with a sequential scan where an index or a place serves (enable_seqscan
  /// off: a plan made while the tasks table was empty scanned it whole at every claim ever
  /// after). For processes whose statements are all lookups by key (`dismantle worker`; see
  /// the README's Several machines for what it saved). Not for servers: a listing's best plan
  /// depends on its page size and position.
  bool generic_plans = false;
  /// PostgreSQL: false for a process that runs no checks and no plans (`serve --workers 0`):
  /// it does not listen for task notifications (one per outcome write of the whole cluster),
  /// and WaitForTaskChange, WaitForNewTasks and WaitForHunger only time out.
  bool task_notifications = true;
};

/// A remembered stability check: the verdict of configuration `mask` (a stable or unstable
/// one; undecided checks are not remembered).
struct StoredVerdict {
  uint64_t mask = 0;
  Verdict verdict = Verdict::kUndecided;
  bool decided_by_statics = false;
};

class Store {
 public:
  virtual ~Store() = default;

  /// Opens `location`: a postgresql:// (or postgres://) URL opens the PostgreSQL store
  /// (OpenPostgres), anything else is a file path for SQLite (OpenSqlite).
  static Result<std::unique_ptr<Store>> Open(const std::string& location,
                                             const StoreOptions& options = {});
  /// Opens (creating if needed) the SQLite database at `path`, creates its folder, locks
  /// "<path>.lock", applies migrations (PRAGMA user_version) and the pragmas.
  /// Errors: kFailedPrecondition if another process (or another Store of this process) holds
  /// the lock (the message says so and names the lock file) or if the schema is newer than this
  /// binary; kInvalidArgument for bad options; kInternal/kUnavailable for SQLite or file-system
  /// failures.
  static Result<std::unique_ptr<Store>> OpenSqlite(const std::string& path,
                                                   const StoreOptions& options = {});
  /// Connects to the PostgreSQL database at `url` (reader_connections connections), applies
  /// migrations (under an advisory lock, so servers starting together do not race) and starts
  /// listening for job changes. Errors: kUnavailable if the database cannot be reached;
  /// kFailedPrecondition if its schema is newer than this binary; kInvalidArgument for bad
  /// options.
  static Result<std::unique_ptr<Store>> OpenPostgres(const std::string& url,
                                                     const StoreOptions& options = {});

  /// Schema version after migrations.
  virtual int schema_version() const = 0;
  /// "sqlite" or "postgresql".
  virtual const char* engine() const = 0;
  /// True if other processes may use the database at once (PostgreSQL).
  virtual bool shared() const = 0;
  /// "ok", or what is wrong (SQLite: the messages of PRAGMA integrity_check).
  virtual Result<std::string> IntegrityCheck() = 0;
  /// Whether the database answers now (readiness). Errors: kUnavailable.
  virtual Result<void> Ping() = 0;
  /// Running jobs that nobody runs any more go back to queued (attempts kept), or to failed
  /// with the error document `lost_error_json` once attempts >= max_attempts; one whose cancel
  /// was requested becomes cancelled. One transaction. SQLite (one process): every running job,
  /// called at start-up. PostgreSQL: the jobs whose lease ran out, called at start-up and then
  /// periodically by every process that runs jobs.
  virtual Result<RecoveryReport> RecoverJobs(const std::string& lost_error_json) = 0;
  /// Renews the leases of running jobs this store claimed. Returns the ids whose lease was lost
  /// (it ran out and the job was claimed again or ended): their runs must stop. SQLite: none.
  virtual Result<std::vector<std::string>> RenewLeases(const std::vector<std::string>& ids) = 0;
  /// Waits until a job may have been changed by another process or `timeout_ms` passes;
  /// `*seen` is the caller's last change count and is updated. Returns true if a change came.
  /// SQLite (no other process): waits the timeout.
  virtual bool WaitForJobChange(uint64_t* seen, int timeout_ms) = 0;
  /// As WaitForJobChange, for jobs that became queued (new, or back in the queue): what an idle
  /// job runner waits for. Progress and ends, which every running job writes, do not count.
  virtual bool WaitForQueuedJob(uint64_t* seen, int timeout_ms) = 0;

  // Meshes. PutMesh is idempotent: the same id again keeps the first record; returns true if
  // it was new.
  virtual Result<bool> PutMesh(const MeshRecord& mesh) = 0;
  /// Errors: kNotFound.
  virtual Result<MeshRecord> GetMesh(const std::string& id) = 0;
  /// Deletes a mesh. Errors: kNotFound; kFailedPrecondition while a scene names it.
  virtual Result<bool> DeleteMesh(const std::string& id) = 0;

  // Scenes. Ids are made by the caller (random, unique).
  /// Inserts a scene; returns true. Errors: kAlreadyExists if the id is taken.
  virtual Result<bool> PutScene(const SceneRecord& scene) = 0;
  /// Errors: kNotFound.
  virtual Result<SceneRecord> GetScene(const std::string& id) = 0;
  /// Newest first; `page_token` "" for the first page. Items carry no `json` (summary only).
  /// Errors: kInvalidArgument for a malformed token.
  virtual Result<Page<SceneRecord>> ListScenes(int page_size, const std::string& page_token) = 0;
  /// Deletes a scene and, in the same transaction, its demonstrations, final jobs, graphs and
  /// the meshes it named that no other scene names. Errors: kNotFound; kFailedPrecondition if
  /// one of its jobs is queued or running.
  virtual Result<bool> DeleteScene(const std::string& id) = 0;

  // Demonstrations. Errors: kNotFound when the scene does not exist; kAlreadyExists if the id
  // is taken.
  virtual Result<bool> PutDemonstration(const DemonstrationRecord& demo) = 0;
  /// Oldest first (assembly demonstrations keep the order they were added).
  virtual Result<std::vector<DemonstrationRecord>> ListDemonstrations(
      const std::string& scene_id) = 0;

  // Jobs.
  /// Inserts a queued job, durably (synchronous=FULL) before returning; state, attempts,
  /// progress, summary, result, error, start/finish times and the cancel flag of `job` are
  /// ignored. If `idempotency_key` is set and a job with that key exists, nothing is inserted:
  /// returns the existing job (its id differs from a proposed `job.id`; the caller compares
  /// request_hash). Errors: kNotFound (scene, or `graph_id` when set), kResourceExhausted when
  /// `max_live` jobs are already queued or running (0 = no limit) or `max_live_per_owner` of
  /// `job.owner`'s are, kAlreadyExists if `job.id` is taken.
  virtual Result<JobRecord> EnqueueJob(const JobRecord& job, int max_live = 0,
                                       int max_live_per_owner = 0) = 0;
  /// Errors: kNotFound.
  virtual Result<JobRecord> GetJob(const std::string& id) = 0;
  /// Newest first, optionally of one scene ("" = all). Errors: kInvalidArgument (token).
  virtual Result<Page<JobRecord>> ListJobs(const std::string& scene_id, int page_size,
                                           const std::string& page_token) = 0;
  /// A queued job becomes running (attempts + 1, started_at set); nullopt if none. Fair among
  /// owners: the oldest job of the owner with the fewest running jobs.
  /// Durable (synchronous=FULL), so a job lost in a crash is counted as an attempt.
  virtual Result<std::optional<JobRecord>> ClaimNextJob() = 0;
  /// Stores the last progress of a running job (cheap; synchronous=NORMAL: survives a process
  /// crash, may be lost on power loss). Returns false, storing nothing, if the job is not
  /// running. Errors: kNotFound.
  virtual Result<bool> UpdateJobProgress(const std::string& id,
                                         const std::string& progress_json) = 0;
  /// Whether a cancel was requested (a worker polls this from a read connection; it never waits
  /// for a write). Errors: kNotFound.
  virtual Result<bool> IsCancelRequested(const std::string& id) = 0;
  /// Marks cancel requested. A queued job becomes cancelled at once (returns it so); a running
  /// one keeps running until its worker stops. Final jobs are unchanged.
  /// Errors: kNotFound.
  virtual Result<JobRecord> RequestCancel(const std::string& id) = 0;
  /// Ends a running job: state (final), summary, result, error and, if `graph` is given, the
  /// graph inserted in the same transaction (job.graph_id = graph->id; the graph's empty
  /// scene_id, job_id and id default to the job's scene, the job and a new id).
  /// Errors: kInvalidArgument if `state` is not final; kNotFound; kFailedPrecondition if the
  /// job is not running; kAlreadyExists if the graph id is taken.
  virtual Result<bool> FinishJob(const std::string& id, JobState state,
                                 const std::string& summary_json, const std::string& result_json,
                                 const std::string& error_json,
                                 const std::optional<GraphRecord>& graph) = 0;
  /// Puts a running job back in the queue (graceful shutdown); the attempt is given back
  /// (attempts - 1), so graceful restarts never fail a job as lost. Returns true
  /// if requeued, false if it became cancelled instead because its cancel had been requested.
  /// Errors: kNotFound; kFailedPrecondition if the job is not running.
  virtual Result<bool> RequeueJob(const std::string& id) = 0;
  /// Number of queued and of running jobs.
  virtual Result<std::pair<int64_t, int64_t>> CountLiveJobs() = 0;

  // Graphs.
  /// Errors: kNotFound.
  virtual Result<GraphRecord> GetGraph(const std::string& id) = 0;
  /// The summary only (no nodes; node_count set). Errors: kNotFound.
  virtual Result<GraphRecord> GetGraphSummary(const std::string& id) = 0;

  // Prepared scene geometry (a cache of derived data, keyed by scene and geometry options).
  /// The stored blob and its format for (`scene_id`, `options_key`), or nullopt if none.
  virtual Result<std::optional<StoredGeometry>> GetSceneGeometry(
      const std::string& scene_id, const std::string& options_key) = 0;
  /// Stores or replaces the blob of (`scene_id`, `options_key`) (synchronous=NORMAL: a lost row
  /// is only rebuilt). Returns false, storing nothing, if the scene no longer exists.
  virtual Result<bool> PutSceneGeometry(const std::string& scene_id, const std::string& options_key,
                                        const StoredGeometry& geometry) = 0;

  // Remembered stability checks, by `check_key` (what decides a check: the scene's geometry,
  // the geometry and stability options; api/ makes the key).
  // They are kept while a scene names their key and go with the last one (DeleteScene).
  /// Records that scene `scene_id` has the geometry of `check_key` (idempotent); a plan names its
  /// key before it reads or writes verdicts. Errors: kNotFound without the scene.
  virtual Result<void> NameCheckKey(const std::string& scene_id, const std::string& check_key) = 0;
  /// Every verdict remembered under `check_key`.
  virtual Result<std::vector<StoredVerdict>> GetVerdicts(const std::string& check_key) = 0;
  /// Remembers `verdicts` under `check_key` (a mask already there keeps its first verdict;
  /// synchronous=NORMAL: a lost row is only checked again).
  virtual Result<void> PutVerdicts(const std::string& check_key,
                                   const std::vector<StoredVerdict>& verdicts) = 0;

  // Check tasks: one plan's stability checks spread over every worker (shared stores only;
  // SQLite answers kUnimplemented).
  /// Publishes `tasks` (queued), all at once; a task whose (check_key, mask) exists is left as
  /// it is.
  virtual Result<void> PublishTasks(const std::vector<CheckTask>& tasks) = 0;
  /// Claims up to `max` tasks, oldest first: running ones whose lease ran out (their worker
  /// died), then queued ones, leaving the queue's last `leave` tasks to others (a worker that
  /// claims ahead of its free threads leaves them to workers with a free thread), but at least
  /// `at_least` of them when there are (the tasks of its free threads). They run under this
  /// store's worker id until lease_ms from now.
  virtual Result<std::vector<CheckTask>> ClaimTasks(int max, int leave = 0, int at_least = 0) = 0;
  /// Renews the leases of tasks this store claimed and still runs.
  virtual Result<void> RenewTaskLeases(const std::vector<CheckTask>& tasks) = 0;
  /// Puts claimed tasks back in the queue (a worker that stops), not counting the attempt.
  virtual Result<void> ReleaseTasks(const std::vector<CheckTask>& tasks) = 0;
  /// Ends claimed tasks with their outcomes (verdicts are also remembered, as PutVerdicts, for
  /// keys a scene still names), and adds them to this worker's totals.
  virtual Result<void> CompleteTasks(const std::vector<TaskOutcome>& outcomes) = 0;
  /// The outcomes of the ended tasks among `masks` of `check_key`.
  virtual Result<std::vector<TaskOutcome>> EndedTasks(const std::string& check_key,
                                                      const std::vector<uint64_t>& masks) = 0;
  /// Deletes the tasks `job_id` published that no worker runs (its plan ended); those running
  /// stay for their outcomes, no longer of the plan (no child goes out with them).
  virtual Result<void> DeleteTasks(const std::string& job_id) = 0;
  /// Tasks by state and worker, and the workers' totals.
  virtual Result<TaskCounts> CountTasks() = 0;
  /// As WaitForJobChange, for tasks published or ended by any process.
  virtual bool WaitForTaskChange(uint64_t* seen, int timeout_ms) = 0;
  /// Tells the other workers that this one has a free check thread and found no task: they
  /// write the outcomes they hold back at once (a plan waits for them to go on) and give back
  /// the tasks they claimed ahead. Shared stores only.
  virtual Result<void> TellHungry() { return {}; }
  /// As WaitForTaskChange, for tasks published or given back only (not ends): what a worker
  /// that found no task waits for. Defaults to WaitForTaskChange.
  virtual bool WaitForNewTasks(uint64_t* seen, int timeout_ms) {
    return WaitForTaskChange(seen, timeout_ms);
  }
  /// As WaitForTaskChange, for TellHungry by another worker (another worker id). Stores without
  /// notifications return false at once.
  virtual bool WaitForHunger(uint64_t* seen, int timeout_ms) {
    (void)seen;
    (void)timeout_ms;
    return false;
  }
  /// The outcomes of `check_key`'s tasks as the notifications of their ends carry them, read
  /// without a query: a subscription collects them from now on, TakeTaskOutcomes hands over
  /// what arrived since the last take. `look_up` says that some end was told without its
  /// outcome (a failed check, a reconnect): EndedTasks finds it. Stores without notifications
  /// (SQLite) collect nothing and always ask for a look-up.
  struct NotifiedOutcomes {
    std::vector<TaskOutcome> outcomes;
    bool look_up = false;
  };
  virtual uint64_t SubscribeTaskOutcomes(const std::string& check_key) {
    (void)check_key;
    return 0;
  }
  virtual NotifiedOutcomes TakeTaskOutcomes(uint64_t subscription) {
    (void)subscription;
    return NotifiedOutcomes{{}, true};
  }
  virtual void UnsubscribeTaskOutcomes(uint64_t subscription) { (void)subscription; }
  /// This store's worker id (StoreOptions::worker_id, or the one made for it).
  virtual const std::string& worker_id() const = 0;

  // Maintenance.
  /// Bytes a write may still add: the free space of the database's file system, and at most
  /// what StoreOptions::max_bytes leaves. Errors: kUnavailable when it cannot be read.
  virtual Result<int64_t> AvailableBytes() = 0;
  /// Checkpoints the WAL into the database and truncates it (call when idle). Returns false if
  /// readers kept it from completing (try again later).
  virtual Result<bool> CheckpointWal() = 0;
};

/// The record EnqueueJob stores for `job`: its id, or a new one; its kind, or "plan"; created
/// at `now_ms` when `created_at_ms` is 0; scene, graph, request, idempotency key, request hash
/// and owner as given; queued, with everything else at its default.
JobRecord QueuedJobRecord(const JobRecord& job, int64_t now_ms);

/// `location` as it may be shown: a PostgreSQL URL without its password, or the absolute path
/// of a SQLite file.
std::string DisplayLocation(const std::string& location);

/// A new random id: 128 bits, 32 lower-case hex characters (not sequential, not guessable).
std::string NewId();
/// SHA-256 of `bytes`, lower-case hex.
std::string Sha256Hex(const std::string& bytes);
/// Milliseconds since the Unix epoch.
int64_t NowMs();

}  // namespace dismantle::db
