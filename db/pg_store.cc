// The Store on PostgreSQL (db/store.h): the same semantics as the SQLite store, for several
// servers and workers on one database. Every write is one transaction on a pooled connection;
// counts that guard a limit (live jobs, quotas) are taken under an advisory lock, and the queue
// is claimed with FOR UPDATE SKIP LOCKED under a lease.

#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <thread>
#include <type_traits>
#include <utility>

#include <sys/eventfd.h>

#include "db/codec.h"
#include "db/pg_handle.h"
#include "db/pg_schema.h"
#include "db/store.h"
#include "db/task_notice.h"

namespace dismantle::db {
namespace {

using pg::Bytes;
using pg::Connection;
using pg::Rows;
using pg::TextArray;
using pg::TextOrNull;

#define DISMANTLE_PG_TRY(expr)                                     \
  do {                                                             \
    if (auto dismantle_pg_try_ = (expr); !dismantle_pg_try_) {     \
      return tl::unexpected(std::move(dismantle_pg_try_).error()); \
    }                                                              \
  } while (false)

// The channel of job changes, and the advisory lock that serialises enqueues (the live-job
// limits count, then insert).
constexpr const char* kJobChannel = "dismantle_jobs";
constexpr const char* kTaskChannel = "dismantle_tasks";

// A worker with a free check thread found no task (Store::TellHungry).
constexpr const char* kHungerChannel = "dismantle_hunger";

// The keys and masks of `tasks`, as text arrays (for unnest).
void KeysAndMasks(const std::vector<CheckTask>& tasks, std::vector<std::string>* keys,
                  std::vector<std::string>* masks) {
  for (const CheckTask& t : tasks) {
    keys->push_back(t.check_key);
    masks->push_back(std::to_string(static_cast<int64_t>(t.mask)));
  }
}

// Whether `a` and `b` go out in one publication statement (the same key of the same plan).
bool OnePublication(const CheckTask& a, const CheckTask& b) {
  return a.check_key == b.check_key && a.job_id == b.job_id && a.scene_id == b.scene_id &&
         a.request_json == b.request_json;
}

// Takes the tasks of the plans `job_ids` (that ended) off them, inside a transaction: the queued
// and ended ones go; the running ones stay for their workers' outcomes, of no plan, so that no
// child goes out with them (CompleteTasks) for a plan that ended. Two statements, as in
// CompleteTasks: the first finds the plans' tasks by plan (tasks_by_job, whatever the planner
// thinks of the table: a worker's plans may be made beside an empty one) and locks them one by
// one by key, in the order every writer of tasks keeps, (check key, mask), waiting for a worker
// that is ending one (the lock then holds its ended row, at its new place; a row that another
// deletion took off the plan meanwhile is left to it);
// the second, whose snapshot comes after those locks, deletes or updates them at their places.
Result<void> TakeTasksOfEndedPlans(Connection& c, const std::vector<std::string>& job_ids) {
  if (job_ids.empty()) return {};
  // (OFFSET 0 keeps each plan's look-up an index probe: a LATERAL without it is flattened into a
  // join, which a plan made for an empty table runs as a walk of the whole index.)
  auto locked = c.Run(
      "SELECT t.tid, t.state FROM (SELECT x.check_key AS k, x.mask AS m "
      "FROM unnest($1::text[]) AS e (id) CROSS JOIN LATERAL (SELECT check_key, mask FROM tasks "
      "WHERE job_id = e.id OFFSET 0) AS x ORDER BY 1, 2) AS s CROSS JOIN LATERAL (SELECT ctid "
      "AS tid, state FROM tasks WHERE check_key = s.k AND mask = s.m AND job_id = ANY ($1) "
      "LIMIT 1 FOR UPDATE) AS t",
      TextArray{&job_ids});
  if (!locked) return tl::unexpected(locked.error());
  if (locked->empty()) return {};
  // The states are those of the rows locked: nothing changes them before the second statement.
  // With no condition but the places, its plan is a TID scan (a state condition lets a plan
  // made for an empty table prefer the partial index of running tasks, and read all of them).
  std::vector<std::string> gone, kept;
  for (int i = 0; i < locked->size(); ++i)
    (locked->Text(i, 1) == "running" ? kept : gone).push_back(locked->Text(i, 0));
  auto taken = c.Run(
      "WITH gone AS (DELETE FROM tasks WHERE ctid = ANY ($1::tid[])) "
      "UPDATE tasks SET job_id = '' WHERE ctid = ANY ($2::tid[])",
      TextArray{&gone}, TextArray{&kept});
  if (!taken) return tl::unexpected(taken.error());
  return {};
}

// The turn before the first of the tasks a plan publishes now, an SQL expression of the plan's
// id `job`: on from the plan's last turn, or from the queue's head, whichever is later. A plan
// that comes while another's long level is queued takes turns with it from the head on; one
// that publishes more of a level, or children, goes behind what is queued (the tasks of one
// turn are claimed by publication).
std::string FirstTurn(std::string_view job) {
  return "greatest((SELECT coalesce(max(turn), 0) FROM tasks WHERE tasks.job_id = " +
         std::string(job) +
         "), (SELECT coalesce(min(turn) - 1, 0) FROM tasks WHERE state = 'queued'))";
}

constexpr int64_t kEnqueueLock = 7420190002;

constexpr const char* kJobColumns =
    "jobs.id, jobs.kind, jobs.scene_id, jobs.graph_id, jobs.state, jobs.request_json, "
    "jobs.progress_json, jobs.summary_json, jobs.result_json, jobs.error_json, "
    "jobs.idempotency_key, jobs.request_hash, jobs.attempts, jobs.created_at_ms, "
    "jobs.started_at_ms, jobs.finished_at_ms, jobs.cancel_requested, jobs.owner, "
    "jobs.lease_owner";

Result<JobRecord> ReadJob(const Rows& rows, int r) {
  JobRecord job;
  job.id = rows.Text(r, 0);
  job.kind = rows.Text(r, 1);
  job.scene_id = rows.Text(r, 2);
  job.graph_id = rows.Text(r, 3);
  const std::string state = rows.Text(r, 4);
  const std::optional<JobState> parsed = ParseJobState(state);
  if (!parsed) return Fail(ErrorCode::kInternal, "job " + job.id + " has unknown state " + state);
  job.state = *parsed;
  job.request_json = rows.Text(r, 5);
  job.progress_json = rows.Text(r, 6);
  job.summary_json = rows.Text(r, 7);
  job.result_json = rows.Text(r, 8);
  job.error_json = rows.Text(r, 9);
  job.idempotency_key = rows.Text(r, 10);
  job.request_hash = rows.Text(r, 11);
  job.attempts = rows.Int(r, 12);
  job.created_at_ms = rows.Int64(r, 13);
  job.started_at_ms = rows.Int64(r, 14);
  job.finished_at_ms = rows.Int64(r, 15);
  job.cancel_requested = rows.Bool(r, 16);
  job.owner = rows.Text(r, 17);
  return job;
}

// The job `id` (locked FOR UPDATE when `lock`), nullopt if there is none; its lease owner in
// `*lease_owner` when given.
Result<std::optional<JobRecord>> LoadJob(Connection& c, const std::string& id, bool lock,
                                         std::string* lease_owner = nullptr) {
  auto rows = c.Run(std::string("SELECT ") + kJobColumns + " FROM jobs WHERE id = $1" +
                        (lock ? " FOR UPDATE" : ""),
                    id);
  if (!rows) return tl::unexpected(rows.error());
  if (rows->empty()) return std::optional<JobRecord>();
  if (lease_owner != nullptr) *lease_owner = rows->Text(0, 18);
  auto job = ReadJob(*rows, 0);
  if (!job) return tl::unexpected(job.error());
  return std::optional<JobRecord>(std::move(*job));
}

Result<JobRecord> LoadExistingJob(Connection& c, const std::string& id, bool lock,
                                  std::string* lease_owner = nullptr) {
  auto job = LoadJob(c, id, lock, lease_owner);
  if (!job) return tl::unexpected(job.error());
  if (!*job) return Fail(ErrorCode::kNotFound, "job " + id + " not found");
  return std::move(**job);
}

// A job notification's payload is the job's id, after "queued " when the job may have become
// queued (new, requeued): only those wake idle job runners (Store::WaitForQueuedJob).
constexpr std::string_view kQueuedMark = "queued ";

Result<void> Notify(Connection& c, const std::string& job_id, bool queued = false) {
  auto r = c.Run("SELECT pg_notify($1, $2)", kJobChannel,
                 queued ? std::string(kQueuedMark) + job_id : job_id);
  if (!r) return tl::unexpected(r.error());
  return {};
}

// A page of a keyset listing from rows that hold at most page_size + 1 items.
template <class T, class ReadRow>
Result<Page<T>> CollectPage(const Rows& rows, int page_size, char listing, ReadRow read_row) {
  Page<T> page;
  for (int r = 0; r < rows.size(); ++r) {
    if (static_cast<int>(page.items.size()) == page_size) {
      const T& last = page.items.back();
      page.next_page_token = EncodePageToken(listing, PageKey{last.created_at_ms, last.id});
      break;
    }
    Result<T> item = read_row(rows, r);
    if (!item) return tl::unexpected(item.error());
    page.items.push_back(std::move(*item));
  }
  return page;
}

Result<PageKey> StartKey(char listing, const std::string& page_token) {
  if (page_token.empty()) return PageKey{std::numeric_limits<int64_t>::max(), ""};
  return DecodePageToken(listing, page_token);
}

// Connections lent to one thread at a time; a broken one is reconnected when lent.
class Pool {
 public:
  class Lease {
   public:
    Lease(Pool* pool, Connection* conn) : pool_(pool), conn_(conn) {}
    Lease(Lease&& other) noexcept
        : pool_(std::exchange(other.pool_, nullptr)), conn_(other.conn_) {}
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    ~Lease() {
      if (pool_ != nullptr) pool_->Return(conn_);
    }
    Connection& operator*() const { return *conn_; }

   private:
    Pool* pool_;
    Connection* conn_;
  };

  void Add(Connection conn) {
    all_.push_back(std::make_unique<Connection>(std::move(conn)));
    free_.push_back(all_.back().get());
  }

 private:
  // Reconnects a broken connection, with backoff: while the database is down, a request fails
  // at once (kUnavailable) instead of every request trying to connect; the pause doubles from
  // 100 ms to 2 s and resets on success.
  Result<void> Reconnect(Connection& conn) {
    using Clock = std::chrono::steady_clock;
    {
      std::lock_guard lock(mutex_);
      if (Clock::now() < next_try_) {
        return Fail(ErrorCode::kUnavailable,
                    "the database is unreachable (" + last_error_ + "); reconnecting with backoff");
      }
    }
    Result<void> reset = conn.Reset();
    std::lock_guard lock(mutex_);
    if (reset) {
      backoff_ms_ = 0;
      next_try_ = Clock::time_point();
      return {};
    }
    backoff_ms_ = backoff_ms_ == 0 ? 100 : std::min(backoff_ms_ * 2, 2000);
    next_try_ = Clock::now() + std::chrono::milliseconds(backoff_ms_);
    last_error_ = reset.error().message;
    return reset;
  }

 public:
  Result<Lease> Acquire() {
    Connection* conn = nullptr;
    {
      std::unique_lock lock(mutex_);
      available_.wait(lock, [this] {
        return !free_.empty();
      });
      conn = free_.back();
      free_.pop_back();
    }
    Lease lease(this, conn);
    // A connection the server closed while it was idle (a restart) is made again before use,
    // so that a request after the database came back does not fail on it.
    if (!conn->Alive()) DISMANTLE_PG_TRY(Reconnect(*conn));
    return lease;
  }

 private:
  void Return(Connection* conn) {
    {
      std::lock_guard lock(mutex_);
      free_.push_back(conn);
    }
    available_.notify_one();
  }

  std::mutex mutex_;
  std::condition_variable available_;
  std::vector<Connection*> free_;
  std::vector<std::unique_ptr<Connection>> all_;
  int backoff_ms_ = 0;
  std::chrono::steady_clock::time_point next_try_;
  std::string last_error_;
};

// LISTENs for job changes on a connection of its own, reconnecting with backoff, and counts
// them for WaitForJobChange.
class Listener {
 public:
  // `tasks`: also the task and hunger channels (a process that runs no checks and no plans
  // needs neither: every outcome write of the cluster notifies them).
  Listener(std::string url, std::string worker_id, bool tasks)
      : url_(std::move(url)), worker_id_(std::move(worker_id)), tasks_(tasks) {
    thread_ = std::thread([this] {
      Loop();
    });
  }
  ~Listener() {
    stopping_ = true;
    const uint64_t one = 1;
    (void)!::write(wake_, &one, sizeof one);  // out of its poll at once
    thread_.join();
    ::close(wake_);
  }

  // kNewTasks counts the task notifications without outcomes (tasks published or given back),
  // kQueuedJobs the job notifications of jobs that became queued.
  enum Channel {
    kJobs = 0,
    kTasks = 1,
    kHunger = 2,
    kNewTasks = 3,
    kQueuedJobs = 4,
    kChannels = 5
  };

  uint64_t Subscribe(const std::string& check_key) {
    std::lock_guard lock(mutex_);
    const uint64_t id = ++last_subscription_;
    inboxes_[id].check_key = check_key;
    return id;
  }
  Store::NotifiedOutcomes Take(uint64_t id) {
    std::lock_guard lock(mutex_);
    auto it = inboxes_.find(id);
    if (it == inboxes_.end()) return Store::NotifiedOutcomes{{}, true};
    Store::NotifiedOutcomes taken;
    taken.outcomes.swap(it->second.outcomes);
    taken.look_up = std::exchange(it->second.look_up, false);
    return taken;
  }
  void Unsubscribe(uint64_t id) {
    std::lock_guard lock(mutex_);
    inboxes_.erase(id);
  }

  // Until the first LISTEN took effect, at most `timeout`: a store that is used at once then
  // misses no notification of its first moments (a missed one is only looked up later).
  bool WaitListening(std::chrono::milliseconds timeout) {
    std::unique_lock lock(mutex_);
    return changed_.wait_for(lock, timeout, [this] {
      return listening_;
    });
  }

  bool Wait(Channel channel, uint64_t* seen, int timeout_ms) {
    std::unique_lock lock(mutex_);
    const bool changed =
        changed_.wait_for(lock, std::chrono::milliseconds(std::max(0, timeout_ms)), [&] {
          return count_[channel] != *seen;
        });
    *seen = count_[channel];
    return changed;
  }

 private:
  // Counts a change on each channel `told` names (indexed by Channel) and hands `notices` to
  // the subscriptions; with `look_up_all`, every plan looks its outcomes up.
  void Bump(const bool (&told)[kChannels], const std::vector<TaskNotice>& notices,
            bool look_up_all) {
    {
      std::lock_guard lock(mutex_);
      listening_ = true;
      for (int c = 0; c < kChannels; ++c)
        if (told[c]) ++count_[c];
      for (auto& [id, inbox] : inboxes_) {
        inbox.look_up = inbox.look_up || look_up_all;
        for (const TaskNotice& notice : notices) {
          if (auto it = notice.outcomes.find(inbox.check_key); it != notice.outcomes.end())
            inbox.outcomes.insert(inbox.outcomes.end(), it->second.begin(), it->second.end());
          for (const std::string& key : notice.look_up)
            if (key.empty() || key == inbox.check_key) inbox.look_up = true;
        }
      }
    }
    changed_.notify_all();
  }

  void Loop() {
    int backoff_ms = 100;
    while (!stopping_) {
      auto conn = Connection::Connect(url_);
      if (conn) {
        auto listening = conn->ExecScript(
            tasks_ ? "LISTEN dismantle_jobs; LISTEN dismantle_tasks; LISTEN dismantle_hunger"
                   : "LISTEN dismantle_jobs");
        if (listening) {
          backoff_ms = 100;
          // Reconnected: whatever changed meanwhile was not told; waiters look again.
          const bool missed[kChannels] = {true, true, false, true, true};
          Bump(missed, {}, true);
          Listen(*conn);
        }
      }
      for (int waited = 0; waited < backoff_ms && !stopping_; waited += 50)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      backoff_ms = std::min(backoff_ms * 2, 2000);
    }
  }

  // Until the connection fails or the listener stops.
  void Listen(Connection& conn) {
    while (!stopping_) {
      pollfd p[2] = {{PQsocket(conn.get()), POLLIN, 0}, {wake_, POLLIN, 0}};
      const int n = ::poll(p, 2, 200);
      if (n < 0) continue;
      if (n > 0 && p[0].revents != 0) {
        if (PQconsumeInput(conn.get()) == 0) return;
        bool told[kChannels] = {};
        std::vector<TaskNotice> notices;
        while (PGnotify* note = PQnotifies(conn.get())) {
          const std::string channel = note->relname;
          if (channel == kHungerChannel) {
            // Another worker's hunger (the payload names the worker).
            told[kHunger] = told[kHunger] || note->extra == nullptr || worker_id_ != note->extra;
          } else if (channel == kTaskChannel) {
            told[kTasks] = true;
            // A task published says nothing (''); an end carries its outcomes.
            if (note->extra != nullptr && note->extra[0] != '\0') {
              notices.push_back(DecodeTaskNotice(note->extra));
            } else {
              told[kNewTasks] = true;
            }
          } else {
            told[kJobs] = true;
            told[kQueuedJobs] =
                told[kQueuedJobs] || (note->extra != nullptr &&
                                      std::string_view(note->extra).rfind(kQueuedMark, 0) == 0);
          }
          PQfreemem(note);
        }
        if (told[kJobs] || told[kTasks] || told[kHunger]) Bump(told, notices, false);
      }
      if (PQstatus(conn.get()) != CONNECTION_OK) return;
    }
  }

  const std::string url_;
  const std::string worker_id_;
  std::atomic<bool> stopping_{false};
  const int wake_ = ::eventfd(0, EFD_CLOEXEC);  // written once, to stop
  std::mutex mutex_;
  std::condition_variable changed_;
  uint64_t count_[kChannels] = {};
  const bool tasks_;
  bool listening_ = false;  // a LISTEN took effect once
  // Outcomes carried by task notifications, for each subscription (a plan waiting for them).
  struct Inbox {
    std::string check_key;
    std::vector<TaskOutcome> outcomes;
    bool look_up = false;
  };
  std::map<uint64_t, Inbox> inboxes_;
  uint64_t last_subscription_ = 0;
  std::thread thread_;
};

class PostgresStore final : public Store {
 public:
  PostgresStore(StoreOptions options, std::string url, int version)
      : options_(std::move(options)), url_(std::move(url)), schema_version_(version) {
    if (options_.worker_id.empty()) options_.worker_id = NewId();
  }

  void AddConnection(Connection conn) { pool_.Add(std::move(conn)); }
  void StartListening() {
    listener_ = std::make_unique<Listener>(url_, options_.worker_id, options_.task_notifications);
    // The database answered Open a moment ago, so this takes a connection's time; if it does
    // not come, the listener goes on trying with backoff and waiters look up what they missed.
    (void)listener_->WaitListening(std::chrono::seconds(5));
  }

  int schema_version() const override { return schema_version_; }
  const char* engine() const override { return "postgresql"; }
  bool shared() const override { return true; }

  Result<std::string> IntegrityCheck() override {
    // The invariants SQLite's integrity_check cannot know: graphs and jobs point at each other.
    return Use([](Connection& c) -> Result<std::string> {
      auto rows = c.Run(
          "SELECT count(*) FROM jobs j LEFT JOIN graphs g ON g.id = j.graph_id "
          "WHERE j.graph_id IS NOT NULL AND g.id IS NULL");
      if (!rows) return tl::unexpected(rows.error());
      if (rows->Int64(0, 0) != 0) {
        return std::to_string(rows->Int64(0, 0)) + " job(s) name a missing graph";
      }
      return std::string("ok");
    });
  }

  Result<void> Ping() override {
    return Use([](Connection& c) -> Result<void> {
      DISMANTLE_PG_TRY(c.Run("SELECT 1"));
      return {};
    });
  }

  Result<RecoveryReport> RecoverJobs(const std::string& lost_error_json) override {
    const int64_t now = Now();
    return Tx([&](Connection& c) -> Result<RecoveryReport> {
      RecoveryReport report;
      // Locked first, skipping rows another process holds (it is finishing or renewing them).
      auto expired = c.Run(
          "SELECT id FROM jobs WHERE state = 'running' AND lease_until_ms < $1 "
          "FOR UPDATE SKIP LOCKED",
          now);
      if (!expired) return tl::unexpected(expired.error());
      if (expired->empty()) return report;
      std::vector<std::string> ids;
      for (int r = 0; r < expired->size(); ++r)
        ids.push_back(expired->Text(r, 0));
      const TextArray list{&ids};
      auto cancelled = c.Run(
          "UPDATE jobs SET state = 'cancelled', finished_at_ms = $1, lease_owner = '' "
          "WHERE id = ANY($2) AND cancel_requested RETURNING id",
          now, list);
      if (!cancelled) return tl::unexpected(cancelled.error());
      auto failed = c.Run(
          "UPDATE jobs SET state = 'failed', error_json = $1, finished_at_ms = $2, "
          "lease_owner = '' WHERE id = ANY($3) AND state = 'running' AND attempts >= $4 "
          "RETURNING id",
          lost_error_json, now, list, options_.max_attempts);
      if (!failed) return tl::unexpected(failed.error());
      auto requeued = c.Run(
          "UPDATE jobs SET state = 'queued', lease_owner = '' "
          "WHERE id = ANY($1) AND state = 'running'",
          list);
      if (!requeued) return tl::unexpected(requeued.error());
      // A job that ended here (failed or cancelled) is never run again: its check tasks go. A
      // requeued one keeps them for its next attempt.
      std::vector<std::string> ended;
      for (const Rows* rows : {&*cancelled, &*failed}) {
        for (int r = 0; r < rows->size(); ++r)
          ended.push_back(rows->Text(r, 0));
      }
      DISMANTLE_PG_TRY(TakeTasksOfEndedPlans(c, ended));
      for (const std::string& id : ids)
        DISMANTLE_PG_TRY(Notify(c, id, true));  // some may be queued again
      report.cancelled = static_cast<int>(cancelled->affected());
      report.failed = static_cast<int>(failed->affected());
      report.requeued = static_cast<int>(requeued->affected());
      return report;
    });
  }

  Result<std::vector<std::string>> RenewLeases(const std::vector<std::string>& ids) override {
    if (ids.empty()) return std::vector<std::string>();
    const int64_t now = Now();
    return Use([&](Connection& c) -> Result<std::vector<std::string>> {
      auto kept = c.Run(
          "UPDATE jobs SET lease_until_ms = $1 WHERE id = ANY($2) AND state = 'running' "
          "AND lease_owner = $3 RETURNING id",
          now + options_.lease_ms, TextArray{&ids}, options_.worker_id);
      if (!kept) return tl::unexpected(kept.error());
      std::set<std::string> held;
      for (int r = 0; r < kept->size(); ++r)
        held.insert(kept->Text(r, 0));
      std::vector<std::string> lost;
      for (const std::string& id : ids)
        if (!held.count(id)) lost.push_back(id);
      return lost;
    });
  }

  bool WaitForJobChange(uint64_t* seen, int timeout_ms) override {
    return listener_->Wait(Listener::kJobs, seen, timeout_ms);
  }
  bool WaitForQueuedJob(uint64_t* seen, int timeout_ms) override {
    return listener_->Wait(Listener::kQueuedJobs, seen, timeout_ms);
  }
  bool WaitForTaskChange(uint64_t* seen, int timeout_ms) override {
    return listener_->Wait(Listener::kTasks, seen, timeout_ms);
  }
  bool WaitForNewTasks(uint64_t* seen, int timeout_ms) override {
    return listener_->Wait(Listener::kNewTasks, seen, timeout_ms);
  }
  const std::string& worker_id() const override { return options_.worker_id; }
  Result<void> TellHungry() override {
    return Use([&](Connection& c) -> Result<void> {
      DISMANTLE_PG_TRY(c.Run("SELECT pg_notify($1, $2)", kHungerChannel, options_.worker_id));
      return {};
    });
  }
  bool WaitForHunger(uint64_t* seen, int timeout_ms) override {
    return listener_->Wait(Listener::kHunger, seen, timeout_ms);
  }

  uint64_t SubscribeTaskOutcomes(const std::string& check_key) override {
    return listener_->Subscribe(check_key);
  }
  NotifiedOutcomes TakeTaskOutcomes(uint64_t subscription) override {
    return listener_->Take(subscription);
  }
  void UnsubscribeTaskOutcomes(uint64_t subscription) override {
    listener_->Unsubscribe(subscription);
  }

  Result<void> PublishTasks(const std::vector<CheckTask>& tasks) override {
    if (tasks.empty()) return {};
    const int64_t now = Now();
    // One statement for the batch (one round trip, atomic: a claimer told of it sees all of
    // it), with one notification when any task was new. Each run of tasks of the same plan
    // (a level's checks) sends its plan's fields once; turns follow the publication's order
    // within each plan. Rows go in by (check key, mask) across the whole batch, the order every
    // writer of tasks keeps (see CompleteTasks), so that no two writers wait for each other,
    // even when two plans of one geometry publish in one batch.
    std::vector<std::string> keys, jobs, scenes, requests, runs, masks;
    for (size_t i = 0; i < tasks.size(); ++i) {
      if (i == 0 || !OnePublication(tasks[i], tasks[i - 1])) {
        keys.push_back(tasks[i].check_key);
        jobs.push_back(tasks[i].job_id);
        scenes.push_back(tasks[i].scene_id);
        requests.push_back(tasks[i].request_json);
      }
      runs.push_back(std::to_string(keys.size()));
      masks.push_back(std::to_string(static_cast<int64_t>(tasks[i].mask)));
    }
    static const std::string kPublish =
        "WITH runs AS (SELECT * FROM unnest($1::text[], $2::text[], $3::text[], $4::text[]) "
        "WITH ORDINALITY AS u (k, j, s, q, r)), "
        "rows AS (SELECT * FROM unnest($5::bigint[], $6::bigint[]) WITH ORDINALITY "
        "AS u (r, m, n)), "
        "firsts AS (SELECT f.j, " +
        FirstTurn("f.j") +
        " AS turn FROM (SELECT DISTINCT j FROM runs) AS f), "
        "added AS (INSERT INTO tasks (check_key, mask, job_id, scene_id, request_json, "
        "created_at_ms, turn) SELECT runs.k, rows.m, runs.j, runs.s, runs.q, $7, "
        "firsts.turn + row_number() OVER (PARTITION BY runs.j ORDER BY rows.n) "
        "FROM rows JOIN runs ON runs.r = rows.r JOIN firsts ON firsts.j = runs.j "
        "ORDER BY runs.k, rows.m ON CONFLICT (check_key, mask) DO NOTHING RETURNING 1) "
        "SELECT pg_notify($8, '') WHERE EXISTS (SELECT 1 FROM added)";
    return Use([&](Connection& c) -> Result<void> {
      DISMANTLE_PG_TRY(c.Run(kPublish, TextArray{&keys}, TextArray{&jobs}, TextArray{&scenes},
                             TextArray{&requests}, TextArray{&runs}, TextArray{&masks}, now,
                             kTaskChannel));
      return {};
    });
  }

  Result<std::vector<CheckTask>> ClaimTasks(int max, int leave, int at_least) override {
    const int64_t now = Now();
    max = std::max(1, max);
    leave = std::max(0, leave);
    at_least = std::clamp(at_least, 0, max);
    return Use([&](Connection& c) -> Result<std::vector<CheckTask>> {
      auto r = c.Run(
          // Expired leases first (their workers died), then the oldest queued tasks but the last
          // `leave` ($5; the queue is counted up to max + leave), or at least $6 of them; the
          // second part runs only when the first found too few. Every part reads an index in
          // its order, and the rows found (locked) are updated by their place (ctid): with a
          // join, a plan made for a small table (workers plan once per connection) hashed the
          // whole table on each claim once thousands of tasks were queued. A row changed by
          // another statement since this one began is at a place it cannot see: it is not
          // claimed, and stays as the other left it.
          "WITH expired AS (SELECT ctid AS tid FROM tasks WHERE state = 'running' AND "
          "lease_until_ms < $1 ORDER BY lease_until_ms LIMIT $2 FOR UPDATE SKIP LOCKED), "
          "queued AS (SELECT ctid AS tid FROM tasks WHERE state = 'queued' ORDER BY turn, seq "
          "LIMIT (SELECT greatest(least($6, count(*)), least($2, count(*) - $5)) FROM (SELECT 1 "
          "FROM tasks WHERE state = 'queued' ORDER BY turn, seq LIMIT $2 + $5) AS depth) "
          "FOR UPDATE SKIP LOCKED), "
          "next AS (SELECT * FROM expired UNION ALL SELECT * FROM queued LIMIT $2) "
          "UPDATE tasks t SET state = 'running', worker = $3, lease_until_ms = $4, "
          "attempts = t.attempts + 1 WHERE t.ctid = ANY (ARRAY(SELECT tid FROM next)) "
          "RETURNING t.check_key, t.mask, t.job_id, t.scene_id, t.request_json, t.attempts, "
          "t.turn, t.seq",
          now, max, options_.worker_id, now + options_.lease_ms, leave, at_least);
      if (!r) return tl::unexpected(r.error());
      // In the queue's order, by turn and publication (RETURNING follows the join's).
      std::vector<std::pair<std::pair<int64_t, int64_t>, CheckTask>> claimed;
      for (int i = 0; i < r->size(); ++i) {
        claimed.emplace_back(std::make_pair(r->Int64(i, 6), r->Int64(i, 7)),
                             CheckTask{r->Text(i, 0), static_cast<uint64_t>(r->Int64(i, 1)),
                                       r->Text(i, 2), r->Text(i, 3), r->Text(i, 4), r->Int(i, 5)});
      }
      std::sort(claimed.begin(), claimed.end(), [](const auto& x, const auto& y) {
        return x.first < y.first;
      });
      std::vector<CheckTask> tasks;
      for (auto& [order, task] : claimed)
        tasks.push_back(std::move(task));
      return tasks;
    });
  }

  Result<void> RenewTaskLeases(const std::vector<CheckTask>& tasks) override {
    if (tasks.empty()) return {};
    const int64_t now = Now();
    std::vector<std::string> keys, masks;
    KeysAndMasks(tasks, &keys, &masks);
    return Use([&](Connection& c) -> Result<void> {
      DISMANTLE_PG_TRY(
          // Each task found by its key (LATERAL ... LIMIT 1: the primary key, whatever plan a
          // worker made beside an empty table) and updated at its place. A task whose row is
          // locked is being ended (or given back): it needs no lease, and waiting for it could
          // close a cycle with the statement that holds it. One changed since this statement
          // began (ended here, or claimed by another worker once its lease ran out) is not
          // renewed, as it should not be.
          c.Run("WITH held AS (SELECT x.tid FROM unnest($2::text[], $3::bigint[]) AS h (k, m) "
                "CROSS JOIN LATERAL (SELECT ctid AS tid, state, worker FROM tasks "
                "WHERE check_key = h.k AND mask = h.m LIMIT 1 FOR UPDATE SKIP LOCKED) AS x "
                "WHERE x.state = 'running' AND x.worker = $4) "
                "UPDATE tasks t SET lease_until_ms = $1 "
                "WHERE t.ctid = ANY (ARRAY(SELECT tid FROM held))",
                now + options_.lease_ms, TextArray{&keys}, TextArray{&masks}, options_.worker_id));
      return {};
    });
  }

  Result<void> ReleaseTasks(const std::vector<CheckTask>& tasks) override {
    if (tasks.empty()) return {};
    std::vector<CheckTask> sorted = tasks;
    std::sort(sorted.begin(), sorted.end(), [](const CheckTask& x, const CheckTask& y) {
      return std::make_pair(std::string_view(x.check_key), static_cast<int64_t>(x.mask)) <
             std::make_pair(std::string_view(y.check_key), static_cast<int64_t>(y.mask));
    });
    std::vector<std::string> keys, masks;
    KeysAndMasks(sorted, &keys, &masks);
    // Two statements in one transaction, as in CompleteTasks: the tasks locked by their keys
    // (in the writers' order) and their places learnt, then, with a snapshot after the locks,
    // put back in the queue at those places, with a notification for the claimers. In one
    // statement, a task whose lease this worker renewed meanwhile would be missed: it would stay
    // running, forgotten here, until its lease ran out.
    return Tx([&](Connection& c) -> Result<void> {
      auto locked = c.Run(
          "SELECT x.tid FROM unnest($1::text[], $2::bigint[]) WITH ORDINALITY AS h (k, m, n) "
          "CROSS JOIN LATERAL (SELECT ctid AS tid, state, worker FROM tasks "
          "WHERE check_key = h.k AND mask = h.m LIMIT 1 FOR UPDATE) AS x "
          "WHERE x.state = 'running' AND x.worker = $3 ORDER BY h.n",
          TextArray{&keys}, TextArray{&masks}, options_.worker_id);
      if (!locked) return tl::unexpected(locked.error());
      if (locked->empty()) return {};
      std::vector<std::string> places;
      for (int i = 0; i < locked->size(); ++i)
        places.push_back(locked->Text(i, 0));
      DISMANTLE_PG_TRY(
          c.Run("WITH back AS (UPDATE tasks t SET state = 'queued', worker = '', "
                "attempts = greatest(t.attempts - 1, 0) WHERE t.ctid = ANY ($1::tid[]) "
                "RETURNING 1) "
                "SELECT pg_notify($2, '') WHERE EXISTS (SELECT 1 FROM back)",
                TextArray{&places}, kTaskChannel));
      return {};
    });
  }

  Result<void> CompleteTasks(const std::vector<TaskOutcome>& outcomes) override {
    if (outcomes.empty()) return {};
    const int64_t now = Now();
    std::vector<std::string> keys, masks, states, verdicts, statics, errors, children;
    int64_t check_ms = 0;
    // By (check key, mask): the order the statement locks the tasks in (see below).
    std::vector<const TaskOutcome*> sorted;
    for (const TaskOutcome& o : outcomes)
      sorted.push_back(&o);
    std::sort(sorted.begin(), sorted.end(), [](const TaskOutcome* x, const TaskOutcome* y) {
      return std::make_pair(std::string_view(x->check_key), static_cast<int64_t>(x->mask)) <
             std::make_pair(std::string_view(y->check_key), static_cast<int64_t>(y->mask));
    });
    for (const TaskOutcome* p : sorted) {
      const TaskOutcome& o = *p;
      keys.push_back(o.check_key);
      masks.push_back(std::to_string(static_cast<int64_t>(o.mask)));
      states.push_back(o.error.empty() ? "done" : "failed");
      verdicts.push_back(std::to_string(EncodeVerdict(o.verdict)));
      statics.push_back(o.decided_by_statics ? "t" : "f");
      errors.push_back(o.error);
      children.push_back(o.with_children && o.error.empty() && o.verdict == Verdict::kStable ? "t"
                                                                                             : "f");
      check_ms += o.check_ms;
    }
    // The notifications carry the outcomes: the plans waiting for them need no query.
    const std::vector<std::string> notices = EncodeTaskNotices(outcomes);
    // Two statements in one transaction (atomic): the first locks the tasks the outcomes end
    // (those still running) and learns their places; the second, whose snapshot is taken after
    // those locks, writes the tasks' ends at those places, the children of stable ones that
    // asked for them (their turns in the plan's order: by parent, then by the body left out,
    // lowest first), the remembered verdicts (stable and unstable ones), the worker's totals
    // and the notifications (one more when a child was new). A child not published because its
    // outcome is known (remembered, or a task that ended) is told with its parent (one payload
    // per parent, at most 63 outcomes): its plan awaits it as published and may not have known
    // it (another plan of the same geometry found it meanwhile).
    // Every row is reached through an index or its place, whatever the planner thinks of the
    // table's size: each task and child is looked up by its key with LATERAL ... LIMIT 1 (the
    // state tested outside, or the planner prefers the partial index of running tasks), and
    // the tasks are updated by place. A join by key would be planned once per connection (a
    // worker's generic plans), often while the table is empty, and then walk or hash every task
    // at each write. The places come from the first statement: a place read in the same
    // statement as the update misses a row that a lease renewal changed meanwhile (its new
    // version is newer than the statement's snapshot; the task stayed running until its lease
    // ran out), and after the locks nothing else changes them.
    // Every writer locks and inserts rows in one order, by (check key, mask): otherwise two
    // workers whose children cross each wait for the other's uncommitted child, a deadlock
    // that PostgreSQL breaks only after deadlock_timeout (1 s of a stalled plan, then a retry).
    static const std::string kLock =
        "SELECT o.n, x.tid FROM unnest($1::text[], $2::bigint[]) WITH ORDINALITY AS o (k, m, n) "
        "CROSS JOIN LATERAL (SELECT ctid AS tid, state FROM tasks WHERE check_key = o.k "
        "AND mask = o.m LIMIT 1 FOR UPDATE) AS x WHERE x.state = 'running' ORDER BY o.n";
    static const std::string kComplete =
        "WITH o AS (SELECT * FROM unnest($1::text[], $2::bigint[], $3::text[], "
        "$4::smallint[], $5::boolean[], $6::text[], $13::boolean[]) WITH ORDINALITY "
        "AS o (k, m, st, v, s, e, c, n)), "
        "hit AS (SELECT o.*, h.tid FROM unnest($14::bigint[], $15::tid[]) AS h (n, tid) "
        "JOIN o ON o.n = h.n), "
        "ended AS (UPDATE tasks t SET state = hit.st, verdict = hit.v, statics = hit.s, "
        "error = hit.e, lease_until_ms = 0 FROM hit WHERE t.ctid = ANY ($15::tid[]) "
        "AND t.ctid = hit.tid "
        "RETURNING t.check_key, t.mask, t.seq, t.job_id, t.scene_id, t.request_json, hit.c), "
        "kids AS (SELECT p.check_key AS k, p.mask & ~(1::bigint << b) AS m, p.mask AS pm, "
        "p.job_id, p.scene_id, p.request_json, p.seq, b FROM ended p, generate_series(0, 63) "
        "AS b WHERE p.c AND p.job_id <> '' AND p.mask & (1::bigint << b) <> 0 "
        "AND p.mask & ~(1::bigint << b) <> 0), "
        "near AS (SELECT kids.*, r.verdict AS rv, r.statics AS rs, t.state AS ts, "
        "t.verdict AS tv, t.statics AS tst FROM kids "
        "LEFT JOIN LATERAL (SELECT verdict, statics FROM verdicts WHERE check_key = kids.k "
        "AND mask = kids.m LIMIT 1) AS r ON true "
        "LEFT JOIN LATERAL (SELECT state, verdict, statics FROM tasks WHERE check_key = kids.k "
        "AND mask = kids.m LIMIT 1) AS t ON true), "
        "fresh AS (SELECT * FROM near WHERE rv IS NULL AND ts IS NULL), "
        "firsts AS (SELECT j.job_id, " +
        FirstTurn("j.job_id") +
        " AS turn FROM (SELECT DISTINCT job_id FROM fresh) AS j), "
        "numbered AS (SELECT k, m, fresh.job_id, scene_id, request_json, "
        "firsts.turn + row_number() OVER (PARTITION BY fresh.job_id ORDER BY seq, b) AS turn "
        "FROM fresh JOIN firsts ON firsts.job_id = fresh.job_id), "
        "added AS (INSERT INTO tasks (check_key, mask, job_id, scene_id, request_json, "
        "created_at_ms, turn) SELECT k, m, job_id, scene_id, request_json, $7, turn "
        "FROM numbered ORDER BY k, m ON CONFLICT (check_key, mask) DO NOTHING RETURNING 1), "
        "kept AS (INSERT INTO verdicts (check_key, mask, verdict, statics, created_at_ms) "
        "SELECT k, m, v, s, $7 FROM o WHERE st = 'done' AND v <> 2 "
        "AND EXISTS (SELECT 1 FROM scene_checks WHERE check_key = o.k) "
        "ORDER BY k, m ON CONFLICT (check_key, mask) DO NOTHING), "
        "counted AS (INSERT INTO workers (id, tasks_done, check_ms, last_seen_ms) "
        "VALUES ($8, $9, $10, $7) ON CONFLICT (id) DO UPDATE SET "
        "tasks_done = workers.tasks_done + excluded.tasks_done, "
        "check_ms = workers.check_ms + excluded.check_ms, "
        "last_seen_ms = excluded.last_seen_ms), "
        "told AS (SELECT k || ':' || string_agg(m::text || '.' || coalesce(rv, tv)::text || "
        "CASE WHEN coalesce(rs, tst) THEN '1' ELSE '0' END, ',' ORDER BY m) AS p FROM near "
        "WHERE rv IS NOT NULL OR ts = 'done' GROUP BY k, pm) "
        "SELECT pg_notify($11, p) FROM unnest($12::text[]) AS p "
        "UNION ALL SELECT pg_notify($11, '') WHERE EXISTS (SELECT 1 FROM added) "
        "UNION ALL SELECT pg_notify($11, p) FROM told";
    return Tx([&](Connection& c) -> Result<void> {
      auto locked = c.Run(kLock, TextArray{&keys}, TextArray{&masks});
      if (!locked) return tl::unexpected(locked.error());
      std::vector<std::string> hits, places;
      for (int i = 0; i < locked->size(); ++i) {
        hits.push_back(std::to_string(locked->Int64(i, 0)));
        places.push_back(locked->Text(i, 1));
      }
      DISMANTLE_PG_TRY(c.Run(kComplete, TextArray{&keys}, TextArray{&masks}, TextArray{&states},
                             TextArray{&verdicts}, TextArray{&statics}, TextArray{&errors}, now,
                             options_.worker_id, static_cast<int64_t>(outcomes.size()), check_ms,
                             kTaskChannel, TextArray{&notices}, TextArray{&children},
                             TextArray{&hits}, TextArray{&places}));
      return {};
    });
  }

  Result<std::vector<TaskOutcome>> EndedTasks(const std::string& check_key,
                                              const std::vector<uint64_t>& masks) override {
    if (masks.empty()) return std::vector<TaskOutcome>();
    std::vector<std::string> texts;
    texts.reserve(masks.size());
    for (uint64_t m : masks)
      texts.push_back(std::to_string(static_cast<int64_t>(m)));
    return Use([&](Connection& c) -> Result<std::vector<TaskOutcome>> {
      // Each mask by its key (LATERAL ... LIMIT 1): with `mask = ANY(...)` a plan made for an
      // empty table read every task of the check key.
      auto r = c.Run(
          "SELECT x.mask, x.verdict, x.statics, x.error FROM unnest($2::bigint[]) AS h (m) "
          "CROSS JOIN LATERAL (SELECT mask, verdict, statics, error, state FROM tasks "
          "WHERE check_key = $1 AND mask = h.m LIMIT 1) AS x WHERE x.state IN ('done', 'failed')",
          check_key, TextArray{&texts});
      if (!r) return tl::unexpected(r.error());
      std::vector<TaskOutcome> out;
      for (int i = 0; i < r->size(); ++i) {
        auto verdict = DecodeVerdict(r->Int64(i, 1));
        if (!verdict) return tl::unexpected(verdict.error());
        TaskOutcome o;
        o.check_key = check_key;
        o.mask = static_cast<uint64_t>(r->Int64(i, 0));
        o.verdict = *verdict;
        o.decided_by_statics = r->Bool(i, 2);
        o.error = r->Text(i, 3);
        out.push_back(std::move(o));
      }
      return out;
    });
  }

  Result<void> DeleteTasks(const std::string& job_id) override {
    return Tx([&](Connection& c) -> Result<void> {
      return TakeTasksOfEndedPlans(c, {job_id});
    });
  }

  Result<TaskCounts> CountTasks() override {
    return Use([&](Connection& c) -> Result<TaskCounts> {
      TaskCounts counts;
      auto r = c.Run(
          "SELECT state, CASE WHEN state = 'queued' THEN '' ELSE worker END AS w, count(*) "
          "FROM tasks GROUP BY 1, 2 ORDER BY 1, 2");
      if (!r) return tl::unexpected(r.error());
      for (int i = 0; i < r->size(); ++i)
        counts.tasks.push_back({r->Text(i, 0), r->Text(i, 1), r->Int64(i, 2)});
      auto w = c.Run("SELECT id, tasks_done, check_ms, last_seen_ms FROM workers ORDER BY id");
      if (!w) return tl::unexpected(w.error());
      for (int i = 0; i < w->size(); ++i)
        counts.workers.push_back({w->Text(i, 0), w->Int64(i, 1), w->Int64(i, 2), w->Int64(i, 3)});
      return counts;
    });
  }

  Result<bool> PutMesh(const MeshRecord& mesh) override {
    const int64_t created = mesh.created_at_ms != 0 ? mesh.created_at_ms : Now();
    return Use([&](Connection& c) -> Result<bool> {
      auto r = c.Run(
          "INSERT INTO meshes (id, format, triangles, volume, watertight, created_at_ms, data) "
          "VALUES ($1, $2, $3, $4, $5, $6, $7) ON CONFLICT (id) DO NOTHING",
          mesh.id, mesh.format, mesh.triangles, mesh.volume, mesh.watertight, created,
          Bytes{mesh.data});
      if (!r) return tl::unexpected(r.error());
      return r->affected() == 1;
    });
  }

  Result<MeshRecord> GetMesh(const std::string& id) override {
    return Use([&](Connection& c) -> Result<MeshRecord> {
      auto r = c.Run(
          "SELECT id, format, triangles, volume, watertight, created_at_ms, data FROM meshes "
          "WHERE id = $1",
          id);
      if (!r) return tl::unexpected(r.error());
      if (r->empty()) return Fail(ErrorCode::kNotFound, "mesh " + id + " not found");
      MeshRecord mesh;
      mesh.id = r->Text(0, 0);
      mesh.format = r->Text(0, 1);
      mesh.triangles = r->Int64(0, 2);
      mesh.volume = r->Double(0, 3);
      mesh.watertight = r->Bool(0, 4);
      mesh.created_at_ms = r->Int64(0, 5);
      mesh.data = r->Bytea(0, 6);
      return mesh;
    });
  }

  Result<bool> DeleteMesh(const std::string& id) override {
    return Tx([&](Connection& c) -> Result<bool> {
      auto exists = c.Run("SELECT 1 FROM meshes WHERE id = $1 FOR UPDATE", id);
      if (!exists) return tl::unexpected(exists.error());
      if (exists->empty()) return Fail(ErrorCode::kNotFound, "mesh " + id + " not found");
      auto named = c.Run("SELECT count(*) FROM scene_meshes WHERE mesh_id = $1", id);
      if (!named) return tl::unexpected(named.error());
      if (named->Int64(0, 0) > 0) {
        return Fail(ErrorCode::kFailedPrecondition, "mesh " + id + " is named by " +
                                                        std::to_string(named->Int64(0, 0)) +
                                                        " scene(s); delete them first");
      }
      DISMANTLE_PG_TRY(c.Run("DELETE FROM meshes WHERE id = $1", id));
      return true;
    });
  }

  Result<bool> PutScene(const SceneRecord& scene) override {
    const int64_t created = scene.created_at_ms != 0 ? scene.created_at_ms : Now();
    return Tx([&](Connection& c) -> Result<bool> {
      DISMANTLE_PG_TRY(c.Run(
          "INSERT INTO scenes (id, name, bodies, created_at_ms, json) VALUES ($1, $2, $3, $4, $5)",
          scene.id, scene.name, scene.bodies, created, scene.json));
      for (const std::string& mesh : scene.mesh_ids) {
        DISMANTLE_PG_TRY(c.Run(
            "INSERT INTO scene_meshes (scene_id, mesh_id) VALUES ($1, $2) ON CONFLICT DO NOTHING",
            scene.id, mesh));
      }
      return true;
    });
  }

  Result<SceneRecord> GetScene(const std::string& id) override {
    return Use([&](Connection& c) -> Result<SceneRecord> {
      auto r = c.Run("SELECT id, name, bodies, created_at_ms, json FROM scenes WHERE id = $1", id);
      if (!r) return tl::unexpected(r.error());
      if (r->empty()) return Fail(ErrorCode::kNotFound, "scene " + id + " not found");
      return SceneRecord{r->Text(0, 0), r->Text(0, 1),  r->Int(0, 2),
                         r->Text(0, 4), r->Int64(0, 3), {}};
    });
  }

  Result<Page<SceneRecord>> ListScenes(int page_size, const std::string& page_token) override {
    Result<PageKey> start = StartKey('s', page_token);
    if (!start) return tl::unexpected(start.error());
    const int size = ClampPageSize(page_size);
    return Use([&](Connection& c) -> Result<Page<SceneRecord>> {
      auto r = c.Run(
          "SELECT id, name, bodies, created_at_ms FROM scenes WHERE (created_at_ms, id) < ($1, $2) "
          "ORDER BY created_at_ms DESC, id DESC LIMIT $3",
          start->created_at_ms, start->id, size + 1);
      if (!r) return tl::unexpected(r.error());
      return CollectPage<SceneRecord>(*r, size, 's', [](const Rows& rows, int i) {
        return Result<SceneRecord>(SceneRecord{
            rows.Text(i, 0), rows.Text(i, 1), rows.Int(i, 2), "", rows.Int64(i, 3), {}});
      });
    });
  }

  Result<bool> DeleteScene(const std::string& id) override {
    return Tx([&](Connection& c) -> Result<bool> {
      auto exists = c.Run("SELECT 1 FROM scenes WHERE id = $1 FOR UPDATE", id);
      if (!exists) return tl::unexpected(exists.error());
      if (exists->empty()) return Fail(ErrorCode::kNotFound, "scene " + id + " not found");
      auto live = c.Run(
          "SELECT count(*) FROM jobs WHERE scene_id = $1 AND state IN ('queued', 'running')", id);
      if (!live) return tl::unexpected(live.error());
      if (live->Int64(0, 0) > 0) {
        return Fail(ErrorCode::kFailedPrecondition,
                    "scene " + id + " has " + std::to_string(live->Int64(0, 0)) +
                        " queued or running job(s); cancel them first");
      }
      auto named = c.Run("SELECT mesh_id FROM scene_meshes WHERE scene_id = $1", id);
      if (!named) return tl::unexpected(named.error());
      std::vector<std::string> meshes;
      for (int r = 0; r < named->size(); ++r)
        meshes.push_back(named->Text(r, 0));
      auto checks = c.Run("SELECT check_key FROM scene_checks WHERE scene_id = $1", id);
      if (!checks) return tl::unexpected(checks.error());
      std::vector<std::string> keys;
      for (int r = 0; r < checks->size(); ++r)
        keys.push_back(checks->Text(r, 0));
      DISMANTLE_PG_TRY(c.Run("DELETE FROM scenes WHERE id = $1", id));
      // The remembered verdicts of keys no other scene names go too.
      if (!keys.empty()) {
        DISMANTLE_PG_TRY(
            c.Run("DELETE FROM verdicts WHERE check_key = ANY($1) AND NOT EXISTS "
                  "(SELECT 1 FROM scene_checks s WHERE s.check_key = verdicts.check_key)",
                  TextArray{&keys}));
      }
      for (const std::string& mesh : meshes) {
        DISMANTLE_PG_TRY(
            c.Run("DELETE FROM meshes WHERE id = $1 AND NOT EXISTS "
                  "(SELECT 1 FROM scene_meshes WHERE mesh_id = $1)",
                  mesh));
      }
      return true;
    });
  }

  Result<bool> PutDemonstration(const DemonstrationRecord& demo) override {
    const int64_t created = demo.created_at_ms != 0 ? demo.created_at_ms : Now();
    const std::string order = EncodeOrder(demo.order);
    return Tx([&](Connection& c) -> Result<bool> {
      auto scene = c.Run("SELECT 1 FROM scenes WHERE id = $1 FOR SHARE", demo.scene_id);
      if (!scene) return tl::unexpected(scene.error());
      if (scene->empty())
        return Fail(ErrorCode::kNotFound, "scene " + demo.scene_id + " not found");
      DISMANTLE_PG_TRY(
          c.Run("INSERT INTO demonstrations (id, scene_id, created_at_ms, body_order) "
                "VALUES ($1, $2, $3, $4)",
                demo.id, demo.scene_id, created, Bytes{order}));
      return true;
    });
  }

  Result<std::vector<DemonstrationRecord>> ListDemonstrations(
      const std::string& scene_id) override {
    return Tx([&](Connection& c) -> Result<std::vector<DemonstrationRecord>> {
      auto scene = c.Run("SELECT 1 FROM scenes WHERE id = $1", scene_id);
      if (!scene) return tl::unexpected(scene.error());
      if (scene->empty()) return Fail(ErrorCode::kNotFound, "scene " + scene_id + " not found");
      auto r = c.Run(
          "SELECT id, scene_id, created_at_ms, body_order FROM demonstrations "
          "WHERE scene_id = $1 ORDER BY created_at_ms, seq",
          scene_id);
      if (!r) return tl::unexpected(r.error());
      std::vector<DemonstrationRecord> demos;
      for (int i = 0; i < r->size(); ++i) {
        auto order = DecodeOrder(r->Bytea(i, 3));
        if (!order) return tl::unexpected(order.error());
        demos.push_back(
            DemonstrationRecord{r->Text(i, 0), r->Text(i, 1), std::move(*order), r->Int64(i, 2)});
      }
      return demos;
    });
  }

  Result<JobRecord> EnqueueJob(const JobRecord& job, int max_live,
                               int max_live_per_owner) override {
    const JobRecord rec = QueuedJobRecord(job, Now());
    return Tx([&](Connection& c) -> Result<JobRecord> {
      // One enqueue at a time across every process: the limits below count, then insert.
      DISMANTLE_PG_TRY(c.Run("SELECT pg_advisory_xact_lock($1)", kEnqueueLock));
      if (!rec.idempotency_key.empty()) {
        auto r =
            c.Run(std::string("SELECT ") + kJobColumns + " FROM jobs WHERE idempotency_key = $1",
                  rec.idempotency_key);
        if (!r) return tl::unexpected(r.error());
        if (!r->empty()) return ReadJob(*r, 0);
      }
      auto scene = c.Run("SELECT 1 FROM scenes WHERE id = $1 FOR SHARE", rec.scene_id);
      if (!scene) return tl::unexpected(scene.error());
      if (scene->empty()) return Fail(ErrorCode::kNotFound, "scene " + rec.scene_id + " not found");
      if (!rec.graph_id.empty()) {
        auto graph = c.Run("SELECT 1 FROM graphs WHERE id = $1 FOR SHARE", rec.graph_id);
        if (!graph) return tl::unexpected(graph.error());
        if (graph->empty())
          return Fail(ErrorCode::kNotFound, "graph " + rec.graph_id + " not found");
      }
      if (max_live > 0) {
        auto live = c.Run("SELECT count(*) FROM jobs WHERE state IN ('queued', 'running')");
        if (!live) return tl::unexpected(live.error());
        if (live->Int64(0, 0) >= max_live) {
          return Fail(ErrorCode::kResourceExhausted,
                      std::to_string(live->Int64(0, 0)) + " jobs are queued or running (limit " +
                          std::to_string(max_live) + "); retry later");
        }
      }
      if (max_live_per_owner > 0) {
        auto mine =
            c.Run("SELECT count(*) FROM jobs WHERE owner = $1 AND state IN ('queued', 'running')",
                  rec.owner);
        if (!mine) return tl::unexpected(mine.error());
        if (mine->Int64(0, 0) >= max_live_per_owner) {
          return Fail(ErrorCode::kResourceExhausted,
                      "you have " + std::to_string(mine->Int64(0, 0)) +
                          " jobs queued or running (limit " + std::to_string(max_live_per_owner) +
                          " per client); retry when one has ended");
        }
      }
      DISMANTLE_PG_TRY(c.Run(
          "INSERT INTO jobs (id, kind, scene_id, graph_id, state, request_json, idempotency_key, "
          "request_hash, created_at_ms, owner) VALUES ($1, $2, $3, $4, 'queued', $5, $6, $7, $8, "
          "$9)",
          rec.id, rec.kind, rec.scene_id, TextOrNull{rec.graph_id}, rec.request_json,
          TextOrNull{rec.idempotency_key}, rec.request_hash, rec.created_at_ms, rec.owner));
      DISMANTLE_PG_TRY(Notify(c, rec.id, true));
      return rec;
    });
  }

  Result<JobRecord> GetJob(const std::string& id) override {
    return Use([&](Connection& c) {
      return LoadExistingJob(c, id, false);
    });
  }

  Result<Page<JobRecord>> ListJobs(const std::string& scene_id, int page_size,
                                   const std::string& page_token) override {
    Result<PageKey> start = StartKey('j', page_token);
    if (!start) return tl::unexpected(start.error());
    const int size = ClampPageSize(page_size);
    return Use([&](Connection& c) -> Result<Page<JobRecord>> {
      const std::string select = std::string("SELECT ") + kJobColumns + " FROM jobs WHERE ";
      const char* order = " ORDER BY created_at_ms DESC, id DESC LIMIT ";
      auto r =
          scene_id.empty()
              ? c.Run(select + "(created_at_ms, id) < ($1, $2)" + order + "$3",
                      start->created_at_ms, start->id, size + 1)
              : c.Run(select + "scene_id = $1 AND (created_at_ms, id) < ($2, $3)" + order + "$4",
                      scene_id, start->created_at_ms, start->id, size + 1);
      if (!r) return tl::unexpected(r.error());
      return CollectPage<JobRecord>(*r, size, 'j', ReadJob);
    });
  }

  Result<std::optional<JobRecord>> ClaimNextJob() override {
    const int64_t now = Now();
    return Tx([&](Connection& c) -> Result<std::optional<JobRecord>> {
      // Fair among owners (the owner with the fewest running jobs first, then the oldest job);
      // rows another process is claiming are skipped, not waited for. The job is updated by
      // its id as a value (`= (SELECT ...)`, a primary key probe): as a join, the plan a
      // worker made beside an empty table walked every job ever run at each claim.
      auto r =
          c.Run(std::string("WITH next AS (SELECT q.id FROM jobs q WHERE q.state = 'queued' "
                            "ORDER BY (SELECT count(*) FROM jobs r WHERE r.state = 'running' AND "
                            "r.owner = q.owner), q.created_at_ms, q.seq LIMIT 1 "
                            "FOR UPDATE SKIP LOCKED) "
                            "UPDATE jobs SET state = 'running', attempts = attempts + 1, "
                            "started_at_ms = $1, lease_owner = $2, lease_until_ms = $3 "
                            "WHERE jobs.id = (SELECT id FROM next) RETURNING ") +
                    kJobColumns,
                now, options_.worker_id, now + options_.lease_ms);
      if (!r) return tl::unexpected(r.error());
      if (r->empty()) return std::optional<JobRecord>();
      auto job = ReadJob(*r, 0);
      if (!job) return tl::unexpected(job.error());
      DISMANTLE_PG_TRY(Notify(c, job->id));
      return std::optional<JobRecord>(std::move(*job));
    });
  }

  Result<bool> UpdateJobProgress(const std::string& id, const std::string& progress_json) override {
    return Tx([&](Connection& c) -> Result<bool> {
      auto r = c.Run(
          "UPDATE jobs SET progress_json = $1 WHERE id = $2 AND state = 'running' "
          "AND lease_owner = $3",
          progress_json, id, options_.worker_id);
      if (!r) return tl::unexpected(r.error());
      if (r->affected() == 1) {
        DISMANTLE_PG_TRY(Notify(c, id));
        return true;
      }
      auto exists = c.Run("SELECT 1 FROM jobs WHERE id = $1", id);
      if (!exists) return tl::unexpected(exists.error());
      if (exists->empty()) return Fail(ErrorCode::kNotFound, "job " + id + " not found");
      return false;
    });
  }

  Result<bool> IsCancelRequested(const std::string& id) override {
    return Use([&](Connection& c) -> Result<bool> {
      auto r = c.Run("SELECT cancel_requested FROM jobs WHERE id = $1", id);
      if (!r) return tl::unexpected(r.error());
      if (r->empty()) return Fail(ErrorCode::kNotFound, "job " + id + " not found");
      return r->Bool(0, 0);
    });
  }

  Result<JobRecord> RequestCancel(const std::string& id) override {
    const int64_t now = Now();
    return Tx([&](Connection& c) -> Result<JobRecord> {
      auto job = LoadExistingJob(c, id, true);
      if (!job) return job;
      if (job->state == JobState::kQueued) {
        DISMANTLE_PG_TRY(c.Run(
            "UPDATE jobs SET state = 'cancelled', cancel_requested = true, finished_at_ms = $1 "
            "WHERE id = $2",
            now, id));
      } else if (job->state == JobState::kRunning) {
        DISMANTLE_PG_TRY(c.Run("UPDATE jobs SET cancel_requested = true WHERE id = $1", id));
      } else {
        return job;
      }
      DISMANTLE_PG_TRY(Notify(c, id));
      return LoadExistingJob(c, id, false);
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
    return Tx([&](Connection& c) -> Result<bool> {
      std::string lease_owner;
      auto job = LoadExistingJob(c, id, true, &lease_owner);
      if (!job) return tl::unexpected(job.error());
      if (job->state != JobState::kRunning) {
        return Fail(ErrorCode::kFailedPrecondition,
                    "job " + id + " is " + JobStateName(job->state) + ", not running");
      }
      if (lease_owner != options_.worker_id) {
        return Fail(ErrorCode::kFailedPrecondition,
                    "job " + id + " is run by another worker (this worker's lease ran out)");
      }
      std::string graph_id = job->graph_id;
      if (graph) {
        GraphRecord stored = *graph;
        if (stored.id.empty()) stored.id = NewId();
        if (stored.scene_id.empty()) stored.scene_id = job->scene_id;
        if (stored.job_id.empty()) stored.job_id = id;
        if (stored.created_at_ms == 0) stored.created_at_ms = now;
        const std::string nodes = EncodeGraphNodes(stored.nodes);
        DISMANTLE_PG_TRY(
            c.Run("INSERT INTO graphs (id, scene_id, job_id, root, node_count, created_at_ms, "
                  "summary_json, nodes) VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
                  stored.id, stored.scene_id, TextOrNull{stored.job_id}, stored.root,
                  static_cast<int64_t>(stored.nodes.size()), stored.created_at_ms,
                  stored.summary_json, Bytes{nodes}));
        graph_id = stored.id;
      }
      DISMANTLE_PG_TRY(
          c.Run("UPDATE jobs SET state = $1, summary_json = $2, result_json = $3, error_json = $4, "
                "graph_id = $5, finished_at_ms = $6, lease_owner = '' WHERE id = $7",
                JobStateName(state), summary_json, result_json, error_json, TextOrNull{graph_id},
                now, id));
      DISMANTLE_PG_TRY(Notify(c, id));
      return true;
    });
  }

  Result<bool> RequeueJob(const std::string& id) override {
    const int64_t now = Now();
    return Tx([&](Connection& c) -> Result<bool> {
      std::string lease_owner;
      auto job = LoadExistingJob(c, id, true, &lease_owner);
      if (!job) return tl::unexpected(job.error());
      if (job->state != JobState::kRunning || lease_owner != options_.worker_id) {
        return Fail(
            ErrorCode::kFailedPrecondition,
            "job " + id + " is " + JobStateName(job->state) +
                (job->state == JobState::kRunning ? " by another worker" : ", not running"));
      }
      DISMANTLE_PG_TRY(Notify(c, id, !job->cancel_requested));
      if (job->cancel_requested) {
        DISMANTLE_PG_TRY(
            c.Run("UPDATE jobs SET state = 'cancelled', finished_at_ms = $1, lease_owner = '' "
                  "WHERE id = $2",
                  now, id));
        return false;
      }
      DISMANTLE_PG_TRY(
          c.Run("UPDATE jobs SET state = 'queued', attempts = greatest(attempts - 1, 0), "
                "lease_owner = '' WHERE id = $1",
                id));
      return true;
    });
  }

  Result<std::pair<int64_t, int64_t>> CountLiveJobs() override {
    return Use([](Connection& c) -> Result<std::pair<int64_t, int64_t>> {
      auto r = c.Run(
          "SELECT count(*) FILTER (WHERE state = 'queued'), "
          "count(*) FILTER (WHERE state = 'running') FROM jobs "
          "WHERE state IN ('queued', 'running')");
      if (!r) return tl::unexpected(r.error());
      return std::pair<int64_t, int64_t>(r->Int64(0, 0), r->Int64(0, 1));
    });
  }

  Result<GraphRecord> GetGraph(const std::string& id) override { return LoadGraph(id, true); }
  Result<GraphRecord> GetGraphSummary(const std::string& id) override {
    return LoadGraph(id, false);
  }

  Result<std::optional<StoredGeometry>> GetSceneGeometry(const std::string& scene_id,
                                                         const std::string& options_key) override {
    return Use([&](Connection& c) -> Result<std::optional<StoredGeometry>> {
      auto r =
          c.Run("SELECT format, data FROM scene_geometry WHERE scene_id = $1 AND options_key = $2",
                scene_id, options_key);
      if (!r) return tl::unexpected(r.error());
      if (r->empty()) return std::optional<StoredGeometry>();
      return std::optional<StoredGeometry>(StoredGeometry{r->Int64(0, 0), r->Bytea(0, 1)});
    });
  }

  Result<bool> PutSceneGeometry(const std::string& scene_id, const std::string& options_key,
                                const StoredGeometry& geometry) override {
    const int64_t created = Now();
    return Use([&](Connection& c) -> Result<bool> {
      // INSERT ... SELECT: nothing is stored when the scene is gone (no foreign-key error).
      auto r = c.Run(
          "INSERT INTO scene_geometry (scene_id, options_key, format, created_at_ms, data) "
          "SELECT $1, $2, $3, $4, $5 WHERE EXISTS (SELECT 1 FROM scenes WHERE id = $1) "
          "ON CONFLICT (scene_id, options_key) DO UPDATE SET format = excluded.format, "
          "created_at_ms = excluded.created_at_ms, data = excluded.data",
          scene_id, options_key, geometry.format, created, Bytes{geometry.data});
      if (!r) {
        // The scene was deleted between the check and the insert.
        if (r.error().code == ErrorCode::kFailedPrecondition) return false;
        return tl::unexpected(r.error());
      }
      return r->affected() == 1;
    });
  }

  Result<void> NameCheckKey(const std::string& scene_id, const std::string& check_key) override {
    return Use([&](Connection& c) -> Result<void> {
      auto named = c.Run(
          "INSERT INTO scene_checks (scene_id, check_key) SELECT id, $2 FROM scenes WHERE id = $1 "
          "ON CONFLICT DO NOTHING RETURNING 1",
          scene_id, check_key);
      if (!named) return tl::unexpected(named.error());
      if (named->empty()) {
        auto scene = c.Run("SELECT 1 FROM scenes WHERE id = $1", scene_id);
        if (!scene) return tl::unexpected(scene.error());
        if (scene->empty()) return Fail(ErrorCode::kNotFound, "scene " + scene_id + " not found");
      }
      return {};
    });
  }

  Result<std::vector<StoredVerdict>> GetVerdicts(const std::string& check_key) override {
    return Use([&](Connection& c) -> Result<std::vector<StoredVerdict>> {
      auto r = c.Run("SELECT mask, verdict, statics FROM verdicts WHERE check_key = $1", check_key);
      if (!r) return tl::unexpected(r.error());
      std::vector<StoredVerdict> out;
      out.reserve(static_cast<size_t>(r->size()));
      for (int i = 0; i < r->size(); ++i) {
        auto verdict = DecodeVerdict(r->Int64(i, 1));
        if (!verdict) return tl::unexpected(verdict.error());
        out.push_back(
            StoredVerdict{static_cast<uint64_t>(r->Int64(i, 0)), *verdict, r->Bool(i, 2)});
      }
      return out;
    });
  }

  Result<void> PutVerdicts(const std::string& check_key,
                           const std::vector<StoredVerdict>& verdicts) override {
    // One statement for the batch: unnest of three arrays.
    std::string masks = "{", kinds = "{", statics = "{";
    bool any = false;
    for (const StoredVerdict& v : verdicts) {
      if (v.verdict == Verdict::kUndecided) continue;
      if (any) {
        masks += ',';
        kinds += ',';
        statics += ',';
      }
      any = true;
      masks += std::to_string(static_cast<int64_t>(v.mask));
      kinds += std::to_string(EncodeVerdict(v.verdict));
      statics += v.decided_by_statics ? "t" : "f";
    }
    if (!any) return {};
    masks += '}';
    kinds += '}';
    statics += '}';
    const int64_t now = Now();
    return Use([&](Connection& c) -> Result<void> {
      DISMANTLE_PG_TRY(
          c.Run("INSERT INTO verdicts (check_key, mask, verdict, statics, created_at_ms) "
                "SELECT $1, m, v, s, $5 FROM unnest($2::bigint[], $3::smallint[], $4::boolean[]) "
                "AS t (m, v, s) ON CONFLICT (check_key, mask) DO NOTHING",
                check_key, masks, kinds, statics, now));
      return {};
    });
  }

  Result<int64_t> AvailableBytes() override {
    // The server's disk is not visible from here: only the configured size limit counts.
    if (options_.max_bytes <= 0) return std::numeric_limits<int64_t>::max() / 4;
    return Use([&](Connection& c) -> Result<int64_t> {
      auto r = c.Run("SELECT pg_database_size(current_database())");
      if (!r) return tl::unexpected(r.error());
      return std::max<int64_t>(0, options_.max_bytes - r->Int64(0, 0));
    });
  }

  Result<bool> CheckpointWal() override { return true; }

 private:
  int64_t Now() const { return options_.now_ms ? options_.now_ms() : NowMs(); }

  // Runs `body` on a pooled connection, outside any explicit transaction.
  template <class Body>
  std::invoke_result_t<Body&, Connection&> Use(Body&& body) {
    auto lease = pool_.Acquire();
    if (!lease) return tl::unexpected(lease.error());
    return body(**lease);
  }

  // Runs `body` in BEGIN ... COMMIT on a pooled connection; rolls back if the body or the
  // commit fails.
  template <class Body>
  std::invoke_result_t<Body&, Connection&> Tx(Body&& body) {
    using R = std::invoke_result_t<Body&, Connection&>;
    auto lease = pool_.Acquire();
    if (!lease) return tl::unexpected(lease.error());
    Connection& c = **lease;
    DISMANTLE_PG_TRY(c.ExecScript("BEGIN"));
    R result = body(c);
    if (result) {
      if (auto committed = c.ExecScript("COMMIT"); !committed) {
        result = tl::unexpected(committed.error());
      }
    }
    if (!result && c.ok() && c.in_transaction()) (void)c.ExecScript("ROLLBACK");
    return result;
  }

  Result<GraphRecord> LoadGraph(const std::string& id, bool with_nodes) {
    return Use([&](Connection& c) -> Result<GraphRecord> {
      auto r = c.Run(with_nodes ? "SELECT id, scene_id, job_id, root, node_count, created_at_ms, "
                                  "summary_json, nodes FROM graphs WHERE id = $1"
                                : "SELECT id, scene_id, job_id, root, node_count, created_at_ms, "
                                  "summary_json FROM graphs WHERE id = $1",
                     id);
      if (!r) return tl::unexpected(r.error());
      if (r->empty()) return Fail(ErrorCode::kNotFound, "graph " + id + " not found");
      GraphRecord graph;
      graph.id = r->Text(0, 0);
      graph.scene_id = r->Text(0, 1);
      graph.job_id = r->Text(0, 2);
      graph.root = static_cast<uint64_t>(r->Int64(0, 3));
      graph.node_count = r->Int64(0, 4);
      graph.created_at_ms = r->Int64(0, 5);
      graph.summary_json = r->Text(0, 6);
      if (with_nodes) {
        auto nodes = DecodeGraphNodes(r->Bytea(0, 7));
        if (!nodes) return tl::unexpected(nodes.error());
        if (static_cast<int64_t>(nodes->size()) != graph.node_count) {
          return Fail(ErrorCode::kInternal, "corrupt graph " + id + ": node count mismatch");
        }
        graph.nodes = std::move(*nodes);
      }
      return graph;
    });
  }

  StoreOptions options_;
  const std::string url_;
  const int schema_version_;
  Pool pool_;
  std::unique_ptr<Listener> listener_;
};

}  // namespace

std::string DisplayLocation(const std::string& location) {
  if (pg::IsPostgresUrl(location)) return pg::RedactUrl(location);
  std::error_code ec;
  const std::filesystem::path absolute = std::filesystem::absolute(location, ec);
  return ec ? location : absolute.string();
}

Result<std::unique_ptr<Store>> Store::OpenPostgres(const std::string& url,
                                                   const StoreOptions& options) {
  if (options.reader_connections < 1 || options.reader_connections > 64) {
    return Fail(ErrorCode::kInvalidArgument, "reader_connections must be in 1..64");
  }
  if (options.max_attempts < 1) {
    return Fail(ErrorCode::kInvalidArgument, "max_attempts must be at least 1");
  }
  if (options.lease_ms < 1000) {
    return Fail(ErrorCode::kInvalidArgument, "lease_ms must be at least 1000");
  }
  // A generic plan is made at a statement's first run on the connection, often while the tasks
  // table is empty: the planner then prefers sequential scans (a claim's update by place read
  // every row of the table, each claim, for the rest of the worker's life). Without them the
  // same plans read the indexes and places they name, whatever the table's size.
  const std::string server_options = options.generic_plans ? pg::kOncePlannedSessionOptions : "";
  auto first = Connection::Connect(url, server_options);
  if (!first) return tl::unexpected(first.error());
  auto version = pg::Migrate(*first);
  if (!version) return tl::unexpected(version.error());
  auto store = std::make_unique<PostgresStore>(options, url, *version);
  store->AddConnection(std::move(*first));
  // One connection more than SQLite's readers: PostgreSQL has no separate writer.
  for (int i = 0; i < options.reader_connections; ++i) {
    auto conn = Connection::Connect(url, server_options);
    if (!conn) return tl::unexpected(conn.error());
    store->AddConnection(std::move(*conn));
  }
  store->StartListening();
  return std::unique_ptr<Store>(std::move(store));
}

}  // namespace dismantle::db
