#include "server/task_worker.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <spdlog/spdlog.h>

#include "api/planning.h"
#include "api/service.h"
#include "core/graph/disassembly_graph.h"
#include "core/physics/stability.h"

namespace dismantle {
namespace {

constexpr size_t kMaxPrepared = 16;

}  // namespace

TaskWorker::TaskWorker(db::Store& store, api::GeometryCache& geometry, api::Metrics& metrics,
                       TaskWorkerOptions options)
    : store_(store), geometry_(geometry), metrics_(metrics), options_(options) {}

TaskWorker::~TaskWorker() {
  Stop();
}

void TaskWorker::Start() {
  checking_ = options_.threads;
  claiming_ = true;
  for (int i = 0; i < options_.threads; ++i)
    checkers_.emplace_back([this] {
      CheckLoop();
    });
  claimer_ = std::thread([this] {
    ClaimLoop();
  });
  writer_ = std::thread([this] {
    WriteLoop();
  });
  keeper_ = std::thread([this] {
    KeepLeases();
  });
  if (store_.shared()) {
    hunger_ = std::thread([this] {
      WatchHunger();
    });
  }
}

void TaskWorker::Stop() {
  if (checkers_.empty()) return;
  stopping_ = true;
  stop_.Cancel();
  ready_cv_.notify_all();
  room_cv_.notify_all();
  for (std::thread& t : checkers_)
    t.join();
  checkers_.clear();
  claimer_.join();
  done_cv_.notify_all();
  writer_.join();  // it writes the outcomes found and gives the rest back
  keeper_.join();
  if (hunger_.joinable()) hunger_.join();
}

template <class Items>
void TaskWorker::Forget(const Items& items) {
  std::lock_guard<std::mutex> lock(mu_);
  for (const auto& item : items)
    held_.erase(TaskKey(item.check_key, item.mask));
}

size_t TaskWorker::ReadyWanted() const {
  const size_t threads = static_cast<size_t>(std::max(1, options_.threads));
  const double most = std::max(1, options_.ready_per_thread);
  double per_thread = most;
  if (check_ms_mean_ > 0)
    per_thread = std::clamp(std::ceil(options_.ready_ms / check_ms_mean_), 1.0, most);
  return threads * static_cast<size_t>(per_thread);
}

bool TaskWorker::AheadDue() const {
  const size_t threads = static_cast<size_t>(std::max(1, options_.threads));
  const size_t want = ReadyWanted();
  const size_t batch = std::clamp(static_cast<size_t>(std::max(1, options_.claim_batch)), size_t{1},
                                  std::max(size_t{1}, want - threads));
  return ready_.size() + batch <= want && std::chrono::steady_clock::now() >= no_ahead_until_;
}

void TaskWorker::ClaimLoop() {
  const int leave = std::max(0, options_.leave_for_others);
  uint64_t seen = 0;
  // The writer's last sweep gives back what is still ready: only after the last claim.
  struct Done {
    TaskWorker* self;
    ~Done() {
      {
        std::lock_guard<std::mutex> lock(self->mu_);
        self->claiming_ = false;
      }
      self->done_cv_.notify_one();
    }
  } done{this};
  // The last claim found fewer tasks than it asked for: the queue holds at most the last ones,
  // left to workers with a free thread. This one claims again when a thread of its own is free,
  // or once tasks were published or given back since (looked at every 5 ms: a claim that would
  // find the same left tasks costs PostgreSQL a statement), or after idle_wait_s.
  bool left = false;
  auto left_since = std::chrono::steady_clock::now();
  bool told_hungry = false;
  while (!stopping_) {
    size_t room = 0;
    size_t free_threads = 0;
    {
      std::unique_lock<std::mutex> lock(mu_);
      const auto ahead = [&] {
        return AheadDue();
      };
      const auto free_thread = [&] {
        return static_cast<size_t>(idle_) > ready_.size();
      };
      room_cv_.wait_for(lock, std::chrono::milliseconds(left ? 5 : 100), [&] {
        return stopping_ || free_thread() || (!left && ahead());
      });
      if (stopping_) return;
      if (free_thread()) free_threads = static_cast<size_t>(idle_) - ready_.size();
      if (free_threads > 0 || ahead()) {
        const size_t want = ReadyWanted();
        room = want - std::min(want, ready_.size());
      }
    }
    if (room == 0) continue;
    // Also from now on: what this claim cannot have seen.
    const bool news = store_.WaitForNewTasks(&seen, 0);
    if (left && free_threads == 0 && !news &&
        std::chrono::steady_clock::now() - left_since <
            std::chrono::duration<double>(options_.idle_wait_s)) {
      continue;
    }
    // The free threads get their tasks whatever is left in the queue; the rest of the claim
    // leaves the queue's last `leave` tasks to the other workers.
    auto claimed = store_.ClaimTasks(static_cast<int>(room), leave, static_cast<int>(free_threads));
    if (!claimed) {
      spdlog::warn("claiming check tasks failed: {}", claimed.error().ToString());
      store_.WaitForNewTasks(&seen, 1000);
      continue;
    }
    const bool none = claimed->empty();
    bool dry = false;
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (db::CheckTask& t : *claimed) {
        held_[TaskKey(t.check_key, t.mask)] = t;
        ready_.push_back(std::move(t));
      }
      dry = ready_.empty();
    }
    if (dry) done_cv_.notify_one();  // nothing to run here: the outcomes found go at once
    if (!none) ready_cv_.notify_all();
    // A claim that found fewer tasks than it asked for drained the queue (but what it leaves to
    // others): the next claim ahead waits for new tasks. One that found none for a free thread
    // waits below.
    const bool idle = none && (free_threads > 0 || leave == 0);
    left = claimed->size() < room && !idle;
    if (left) left_since = std::chrono::steady_clock::now();
    // A free thread found no task: the outcomes other workers hold may be what the plans wait
    // for to publish more, and the tasks they claimed ahead may be the last ones. Told once
    // until tasks are found again.
    if (!none) told_hungry = false;
    if (claimed->size() < free_threads && !told_hungry) {
      told_hungry = true;
      (void)store_.TellHungry();
    }
    if (idle) {
      // Woken by tasks published or given back, not by other workers' outcomes.
      store_.WaitForNewTasks(&seen, static_cast<int>(options_.idle_wait_s * 1000));
    }
  }
}

void TaskWorker::CheckLoop() {
  for (;;) {
    db::CheckTask task;
    {
      std::unique_lock<std::mutex> lock(mu_);
      ++idle_;
      if (ready_.empty()) room_cv_.notify_one();  // a free thread: the claimer takes the last tasks
      ready_cv_.wait(lock, [&] {
        return stopping_ || !ready_.empty();
      });
      --idle_;
      if (stopping_ || ready_.empty()) break;
      task = std::move(ready_.front());
      ready_.pop_front();
      // Threads woken for nothing take the processor from the checks: the claimer only when it
      // has a claim to make.
      if (AheadDue()) room_cv_.notify_one();
    }
    const auto started = std::chrono::steady_clock::now();
    std::optional<db::TaskOutcome> outcome = Run(task);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started)
            .count();
    bool wake_writer = true;
    {
      std::lock_guard<std::mutex> lock(mu_);
      // Stopped before or in the middle: not an outcome, the task goes back.
      if (outcome) {
        check_ms_mean_ = check_ms_mean_ > 0 ? 0.9 * check_ms_mean_ + 0.1 * ms : std::max(ms, 0.1);
        if (done_.empty()) first_done_at_ = std::chrono::steady_clock::now();
        done_.push_back(std::move(*outcome));
        // The writer waits for its first outcome, then until its batch is full, its delay is
        // over or it must write at once.
        wake_writer = done_.size() == 1 || ready_.empty() || hungry_ ||
                      done_.size() >= static_cast<size_t>(std::max(1, options_.write_batch));
      } else {
        give_back_.push_back(std::move(task));
      }
    }
    if (wake_writer) done_cv_.notify_one();
  }
  std::lock_guard<std::mutex> lock(mu_);
  --checking_;
  done_cv_.notify_one();
}

void TaskWorker::WriteLoop() {
  for (;;) {
    std::vector<db::TaskOutcome> outcomes;
    std::vector<db::CheckTask> back;
    bool last = false;
    {
      std::unique_lock<std::mutex> lock(mu_);
      const auto ended = [&] {
        return stopping_ && checking_ == 0 && !claiming_;
      };
      done_cv_.wait(lock, [&] {
        return !done_.empty() || !give_back_.empty() || ended();
      });
      // Outcomes found while tasks are still queued wait a little for others, so that they
      // are written (and read by their plans) together.
      const auto write_by =
          first_done_at_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                               std::chrono::duration<double>(options_.write_delay_s));
      done_cv_.wait_until(lock, write_by, [&] {
        return ready_.empty() || hungry_ || stopping_ || !give_back_.empty() ||
               done_.size() >= static_cast<size_t>(std::max(1, options_.write_batch));
      });
      if (!done_.empty()) hungry_ = false;
      outcomes.swap(done_);
      back.swap(give_back_);
      // The checks and the claims have ended: what was claimed and never started goes back.
      if (ended()) {
        last = true;
        for (db::CheckTask& t : ready_)
          back.push_back(std::move(t));
        ready_.clear();
      }
    }
    if (!outcomes.empty()) {
      Result<void> written = store_.CompleteTasks(outcomes);
      for (int attempt = 1; !written && attempt < 3; ++attempt) {
        spdlog::info("storing {} check outcomes failed (try {} of 3), trying again: {}",
                     outcomes.size(), attempt, written.error().ToString());
        std::this_thread::sleep_for(std::chrono::milliseconds(200 * attempt));
        written = store_.CompleteTasks(outcomes);
      }
      if (!written) {
        // Their leases run out and another worker checks them again.
        spdlog::warn("storing {} check outcomes failed: {}", outcomes.size(),
                     written.error().ToString());
      } else {
        metrics_.AddSimulations(static_cast<int64_t>(outcomes.size()));
      }
      Forget(outcomes);
    }
    if (!back.empty()) {
      (void)store_.ReleaseTasks(back);
      Forget(back);
    }
    if (last) return;
  }
}

void TaskWorker::KeepLeases() {
  auto last = std::chrono::steady_clock::now();
  while (!stopping_) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (std::chrono::steady_clock::now() - last <
        std::chrono::duration<double>(options_.lease_renew_s)) {
      continue;
    }
    last = std::chrono::steady_clock::now();
    std::vector<db::CheckTask> held;
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (const auto& [key, task] : held_)
        held.push_back(task);
    }
    if (auto renewed = store_.RenewTaskLeases(held); !renewed) {
      spdlog::warn("renewing task leases failed: {}", renewed.error().ToString());
    }
  }
}

void TaskWorker::WatchHunger() {
  const size_t threads = static_cast<size_t>(std::max(1, options_.threads));
  uint64_t seen = 0;
  (void)store_.WaitForHunger(&seen, 0);  // from now on
  while (!stopping_) {
    if (!store_.WaitForHunger(&seen, 200)) continue;
    // Another worker has a free thread and no task: the outcomes held here are written now,
    // and the tasks claimed ahead beyond one per thread go back for it (the newest ones; no
    // claim ahead for a moment, so that they are not claimed back).
    std::vector<db::CheckTask> surplus;
    {
      std::lock_guard<std::mutex> lock(mu_);
      hungry_ = true;
      while (ready_.size() > threads) {
        surplus.push_back(std::move(ready_.back()));
        ready_.pop_back();
      }
      if (!surplus.empty()) {
        no_ahead_until_ = std::chrono::steady_clock::now() + std::chrono::milliseconds(20);
      }
    }
    done_cv_.notify_one();
    if (surplus.empty()) continue;
    if (auto released = store_.ReleaseTasks(surplus); !released) {
      // Their leases run out and they are claimed again.
      spdlog::warn("giving back {} check tasks failed: {}", surplus.size(),
                   released.error().ToString());
      continue;
    }
    Forget(surplus);
  }
}

Result<std::shared_ptr<const TaskWorker::Prepared>> TaskWorker::Prepare(const db::CheckTask& task) {
  const auto key = std::make_pair(task.scene_id, task.request_json);
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (auto it = prepared_.find(key); it != prepared_.end()) return it->second;
  }
  auto record = store_.GetScene(task.scene_id);
  if (!record) return tl::unexpected(record.error());
  auto scene = api::ParseStoredScene(store_, record->json);
  if (!scene) return tl::unexpected(scene.error());
  // The request was validated when its plan was accepted.
  PlanLimits generous;
  generous.max_threads = 1024;
  generous.max_configurations = INT64_MAX;
  generous.max_time_limit_s = 1e9;
  auto request = ParsePlanRequest(task.request_json, generous, *scene);
  if (!request) return tl::unexpected(request.error());
  auto prepared = std::make_shared<Prepared>();
  prepared->scene = std::move(*scene);
  prepared->request = *request;
  auto geometry =
      geometry_.Get(task.scene_id, prepared->scene, PlanGeometryOptions(prepared->request), stop_);
  if (!geometry) return tl::unexpected(geometry.error());
  prepared->geometry = *geometry;
  std::lock_guard<std::mutex> lock(mu_);
  if (prepared_.size() >= kMaxPrepared) prepared_.clear();
  prepared_[key] = prepared;
  return std::shared_ptr<const Prepared>(prepared);
}

std::optional<db::TaskOutcome> TaskWorker::Run(const db::CheckTask& task) {
  db::TaskOutcome out;
  out.check_key = task.check_key;
  out.mask = task.mask;
  const auto start = std::chrono::steady_clock::now();
  if (task.attempts > options_.max_attempts) {
    out.error = "the check was claimed " + std::to_string(task.attempts - 1) +
                " times by workers that stopped before it ended";
    return out;
  }
  auto prepared = Prepare(task);
  if (!prepared) {
    if (prepared.error().code == ErrorCode::kCancelled) return std::nullopt;  // stopping
    // The database is away (a restart): not the check's failure; the task goes back.
    if (prepared.error().code == ErrorCode::kUnavailable) {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      return std::nullopt;
    }
    out.error = prepared.error().message;
    return out;
  }
  const Prepared& p = **prepared;
  auto report = CheckStability(p.scene, *p.geometry, task.mask, p.request.stability, stop_);
  if (!report) {
    if (report.error().code == ErrorCode::kCancelled && stopping_) return std::nullopt;
    out.error = report.error().ToString();
  } else {
    out.verdict = report->verdict;
    out.decided_by_statics = report->decided_by_statics;
    // A graph plan without A, B and C checks every child of a stable configuration: they go
    // out with this outcome, one round trip sooner than the plan would publish them and
    // without its statement (RemoteChecks::PublishChildrenOfStable).
    out.with_children = out.verdict == Verdict::kStable && ChecksEveryChildOfStable(p.request) &&
                        !DisassemblyGraph::IsTerminal(task.mask);
  }
  out.check_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                     std::chrono::steady_clock::now() - start)
                     .count();
  return out;
}

}  // namespace dismantle
