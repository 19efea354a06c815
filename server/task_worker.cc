#include "server/task_worker.h"

#include <chrono>
#include <condition_variable>

#include <spdlog/spdlog.h>

#include "api/planning.h"
#include "api/service.h"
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
  for (int i = 0; i < options_.threads; ++i)
    threads_.emplace_back([this] {
      Loop();
    });
  keeper_ = std::thread([this] {
    KeepLeases();
  });
}

void TaskWorker::Stop() {
  if (threads_.empty()) return;
  stopping_ = true;
  stop_.Cancel();
  for (std::thread& t : threads_)
    t.join();
  threads_.clear();
  if (keeper_.joinable()) keeper_.join();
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
      held.assign(in_flight_.begin(), in_flight_.end());
    }
    if (auto renewed = store_.RenewTaskLeases(held); !renewed) {
      spdlog::warn("renewing task leases failed: {}", renewed.error().ToString());
    }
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
  }
  out.check_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                     std::chrono::steady_clock::now() - start)
                     .count();
  return out;
}

void TaskWorker::Loop() {
  uint64_t seen = 0;
  while (!stopping_) {
    auto claimed = store_.ClaimTasks(options_.batch);
    if (!claimed) {
      spdlog::warn("claiming check tasks failed: {}", claimed.error().ToString());
      store_.WaitForTaskChange(&seen, 1000);
      continue;
    }
    if (claimed->empty()) {
      store_.WaitForTaskChange(&seen, static_cast<int>(options_.idle_wait_s * 1000));
      continue;
    }
    std::vector<std::list<db::CheckTask>::iterator> mine;
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (const db::CheckTask& t : *claimed)
        mine.push_back(in_flight_.insert(in_flight_.end(), t));
    }
    // Claimed in a batch, ended one by one: a plan waits for each outcome, not for the batch.
    std::vector<db::CheckTask> give_back;
    for (const db::CheckTask& task : *claimed) {
      std::optional<db::TaskOutcome> outcome;
      if (!stopping_) outcome = Run(task);
      // Stopped before or in the middle: not an outcome, the task goes back.
      if (!outcome) {
        give_back.push_back(task);
        continue;
      }
      Result<void> written = store_.CompleteTasks({*outcome});
      for (int attempt = 1; !written && attempt < 3; ++attempt) {
        std::this_thread::sleep_for(std::chrono::milliseconds(200 * attempt));
        written = store_.CompleteTasks({*outcome});
      }
      if (!written) {
        // Its lease runs out and another worker checks it again.
        spdlog::warn("storing a check outcome failed: {}", written.error().ToString());
      } else {
        metrics_.AddSimulations(1);
      }
    }
    if (!give_back.empty()) (void)store_.ReleaseTasks(give_back);
    std::lock_guard<std::mutex> lock(mu_);
    for (auto it : mine)
      in_flight_.erase(it);
  }
}

}  // namespace dismantle
