#include "server/remote_checks.h"

#include <chrono>

#include <spdlog/spdlog.h>

namespace dismantle {
namespace {

// How often every pending check is published again: a task deleted by another plan that
// ended (plans share tasks) comes back.
constexpr auto kRepublish = std::chrono::seconds(2);

}  // namespace

RemoteChecks::RemoteChecks(db::Store& store, std::string job_id, std::string scene_id,
                           std::string request_json, std::string check_key)
    : store_(store),
      job_id_(std::move(job_id)),
      scene_id_(std::move(scene_id)),
      request_json_(std::move(request_json)),
      check_key_(std::move(check_key)) {
  pump_ = std::thread([this] {
    Pump();
  });
}

RemoteChecks::~RemoteChecks() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  pump_cv_.notify_all();
  pump_.join();
  if (auto deleted = store_.DeleteTasks(job_id_); !deleted) {
    spdlog::warn("job {}: deleting its check tasks failed: {}", job_id_,
                 deleted.error().ToString());
  }
}

RemoteCheckFn RemoteChecks::Fn() {
  return [this](uint64_t mask, const CancelToken& cancel) {
    return Check(mask, cancel);
  };
}

Result<CheckOutcome> RemoteChecks::Check(uint64_t mask, const CancelToken& cancel) {
  std::unique_lock<std::mutex> lock(mu_);
  if (pending_.try_emplace(mask).second) {
    // The pump publishes what the level's threads asked for together, in one statement.
    to_publish_.push_back(mask);
    pump_cv_.notify_one();
  }
  for (;;) {
    auto it = pending_.find(mask);
    if (it->second.ended) {
      const CheckOutcome outcome = it->second.outcome;
      const std::string error = it->second.error;
      pending_.erase(it);
      if (!error.empty()) return Fail(ErrorCode::kInternal, error);
      return outcome;
    }
    if (cancel.cancelled()) {
      pending_.erase(it);
      return Fail(ErrorCode::kCancelled, "plan cancelled");
    }
    // Woken by its outcome; every 50 ms it also looks at the cancel token.
    it->second.cv.wait_for(lock, std::chrono::milliseconds(50));
  }
}

void RemoteChecks::Pump() {
  using Clock = std::chrono::steady_clock;
  uint64_t seen = 0;
  auto last_republish = Clock::now();
  auto last_poll = Clock::now();
  for (;;) {
    std::vector<uint64_t> publish, waiting;
    {
      std::unique_lock<std::mutex> lock(mu_);
      // New checks wake this at once; otherwise it looks for outcomes every 5 ms.
      pump_cv_.wait_for(lock, std::chrono::milliseconds(5), [&] {
        return stopping_ || !to_publish_.empty();
      });
      if (stopping_) return;
      const bool again = Clock::now() - last_republish > kRepublish;
      if (again) last_republish = Clock::now();
      publish.swap(to_publish_);
      for (const auto& [mask, slot] : pending_) {
        if (slot.ended) continue;
        waiting.push_back(mask);
        if (again) publish.push_back(mask);
      }
    }
    if (!publish.empty()) {
      std::vector<db::CheckTask> tasks;
      tasks.reserve(publish.size());
      for (uint64_t mask : publish)
        tasks.push_back(db::CheckTask{check_key_, mask, job_id_, scene_id_, request_json_, 0});
      if (auto published = store_.PublishTasks(tasks); !published) {
        spdlog::warn("job {}: publishing {} checks failed: {}", job_id_, tasks.size(),
                     published.error().ToString());
        std::lock_guard<std::mutex> lock(mu_);
        to_publish_.insert(to_publish_.end(), publish.begin(), publish.end());
      }
    }
    // Outcomes are read when a task ended somewhere (a notification), and every half second in
    // case a notification was lost (a reconnect).
    const bool changed = store_.WaitForTaskChange(&seen, 0);
    if (waiting.empty() ||
        (!changed && Clock::now() - last_poll < std::chrono::milliseconds(500))) {
      continue;
    }
    last_poll = Clock::now();
    auto ended = store_.EndedTasks(check_key_, waiting);
    if (!ended) continue;
    std::lock_guard<std::mutex> lock(mu_);
    for (const db::TaskOutcome& o : *ended) {
      auto it = pending_.find(o.mask);
      if (it == pending_.end() || it->second.ended) continue;
      it->second.ended = true;
      it->second.outcome = CheckOutcome{o.verdict, o.decided_by_statics};
      it->second.error = o.error;
      it->second.cv.notify_one();
    }
  }
}

}  // namespace dismantle
