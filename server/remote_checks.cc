#include "server/remote_checks.h"

#include <chrono>

#include <spdlog/spdlog.h>

#include "core/graph/disassembly_graph.h"

namespace dismantle {
namespace {

// How often every pending check is published again: a task deleted by another plan that
// ended (plans share tasks) comes back, a child its parent's worker left to another plan's task
// among them. (A child the database knew is told with its parent: Store::CompleteTasks.)
constexpr auto kRepublish = std::chrono::seconds(2);
// Outcomes kept before their slots at most (RemoteChecks::early_).
constexpr size_t kMaxEarly = 4096;

}  // namespace

RemoteChecks::RemoteChecks(db::Store& store, std::string job_id, std::string scene_id,
                           std::string request_json, std::string check_key, int in_flight)
    : store_(store),
      job_id_(std::move(job_id)),
      scene_id_(std::move(scene_id)),
      request_json_(std::move(request_json)),
      check_key_(std::move(check_key)),
      subscription_(store_.SubscribeTaskOutcomes(check_key_)),
      runner_(in_flight) {
  publisher_ = std::thread([this] {
    Publish();
  });
  collector_ = std::thread([this] {
    Collect();
  });
}

RemoteChecks::~RemoteChecks() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  publish_cv_.notify_all();
  collect_cv_.notify_all();
  publisher_.join();
  collector_.join();
  store_.UnsubscribeTaskOutcomes(subscription_);
  if (auto deleted = store_.DeleteTasks(job_id_); !deleted) {
    spdlog::warn("job {}: deleting its check tasks failed: {}", job_id_,
                 deleted.error().ToString());
  }
}

void RemoteChecks::PublishChildrenOfStable(CheckMemory* memory) {
  std::lock_guard<std::mutex> lock(mu_);
  children_ = true;
  memory_ = memory;
}

bool RemoteChecks::Add(uint64_t mask, bool published) {
  auto [it, added] = pending_.try_emplace(mask);
  if (!added) return false;
  ++awaited_;
  if (auto early = early_.find(mask); early != early_.end()) {
    End(it->second, early->second);
    early_.erase(early);
    return true;
  }
  if (!published) {
    to_publish_.push_back(mask);
    publish_cv_.notify_one();
  }
  collect_cv_.notify_one();
  return true;
}

void RemoteChecks::End(Slot& slot, const db::TaskOutcome& o) {
  slot.ended = true;
  --awaited_;
  slot.outcome = CheckOutcome{o.verdict, o.decided_by_statics};
  slot.error = o.error;
  slot.cv.notify_one();
}

RemoteCheckFn RemoteChecks::Fn() {
  return [this](uint64_t mask, const CancelToken& cancel) {
    return Check(mask, cancel);
  };
}

Result<CheckOutcome> RemoteChecks::Check(uint64_t mask, const CancelToken& cancel) {
  std::unique_lock<std::mutex> lock(mu_);
  Add(mask);  // or published already: by another thread, or as the child of a stable one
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
      --awaited_;
      pending_.erase(it);
      return Fail(ErrorCode::kCancelled, "plan cancelled");
    }
    // Woken by its outcome; every 200 ms it also looks at the cancel token.
    it->second.cv.wait_for(lock, std::chrono::milliseconds(200));
  }
}

void RemoteChecks::Publish() {
  using Clock = std::chrono::steady_clock;
  auto last_republish = Clock::now();
  for (;;) {
    std::vector<uint64_t> publish;
    {
      std::unique_lock<std::mutex> lock(mu_);
      // New checks wake this at once: the checks a level's threads ask for together go out in
      // one statement.
      publish_cv_.wait_for(lock, kRepublish, [&] {
        return stopping_ || !to_publish_.empty();
      });
      if (stopping_) return;
      publish.swap(to_publish_);
      if (Clock::now() - last_republish > kRepublish) {
        last_republish = Clock::now();
        for (const auto& [mask, slot] : pending_)
          if (!slot.ended) publish.push_back(mask);
      }
    }
    if (publish.empty()) continue;
    std::vector<db::CheckTask> tasks;
    tasks.reserve(publish.size());
    for (uint64_t mask : publish)
      tasks.push_back(db::CheckTask{check_key_, mask, job_id_, scene_id_, request_json_, 0});
    if (auto published = store_.PublishTasks(tasks); !published) {
      spdlog::warn("job {}: publishing {} checks failed: {}", job_id_, tasks.size(),
                   published.error().ToString());
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      std::lock_guard<std::mutex> lock(mu_);
      to_publish_.insert(to_publish_.end(), publish.begin(), publish.end());
    }
  }
}

void RemoteChecks::Collect() {
  using Clock = std::chrono::steady_clock;
  uint64_t seen = 0;
  auto last_poll = Clock::now();
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      collect_cv_.wait(lock, [&] {
        return stopping_ || awaited_ > 0;
      });
      if (stopping_) return;
    }
    // Outcomes arrive with the notifications of their ends (no query). The table is read
    // when a notification did not carry one (a failed check, a reconnect), and every half
    // second in case one was lost. The awaited checks are listed after the wait, so that an
    // outcome told meanwhile is not missed.
    (void)store_.WaitForTaskChange(&seen, 100);
    db::Store::NotifiedOutcomes notified = store_.TakeTaskOutcomes(subscription_);
    if (!notified.outcomes.empty()) Apply(notified.outcomes);
    if (!notified.look_up && Clock::now() - last_poll < std::chrono::milliseconds(500)) continue;
    last_poll = Clock::now();
    std::vector<uint64_t> waiting;
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (const auto& [mask, slot] : pending_)
        if (!slot.ended) waiting.push_back(mask);
    }
    if (waiting.empty()) continue;
    auto ended = store_.EndedTasks(check_key_, waiting);
    if (!ended) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      continue;
    }
    Apply(*ended);
  }
}

void RemoteChecks::Apply(const std::vector<db::TaskOutcome>& outcomes) {
  // The children of each stable one, but remembered ones (recalled outside mu_: the memory has
  // its own lock). A single body is a leaf of the graph: it has no children to check.
  std::vector<std::vector<uint64_t>> children(outcomes.size());
  if (children_) {
    for (size_t i = 0; i < outcomes.size(); ++i) {
      const db::TaskOutcome& o = outcomes[i];
      if (!o.error.empty() || o.verdict != Verdict::kStable ||
          DisassemblyGraph::IsTerminal(o.mask)) {
        continue;
      }
      for (uint64_t rest = o.mask; rest != 0; rest &= rest - 1) {
        const uint64_t child = o.mask & ~(rest & -rest);
        if (memory_ == nullptr || !memory_->Recall(child)) children[i].push_back(child);
      }
    }
  }
  // A parent's slot ends with its children awaited in the same critical section: a search
  // thread woken by the end that asks for a child finds it awaited (published by the parent's
  // worker, or here), not new. A child already asked for is not published again.
  std::lock_guard<std::mutex> lock(mu_);
  for (size_t i = 0; i < outcomes.size(); ++i) {
    const db::TaskOutcome& o = outcomes[i];
    auto it = pending_.find(o.mask);
    if (it == pending_.end()) {
      // Kept for its slot, if one comes (bounded: a plan sharing the key may end others).
      if (children_ && o.error.empty()) {
        if (early_.size() >= kMaxEarly) early_.clear();
        early_.emplace(o.mask, o);
      }
      continue;
    }
    if (it->second.ended) continue;
    End(it->second, o);
    if (stopping_) continue;
    for (uint64_t child : children[i])
      Add(child, o.with_children);
  }
}

}  // namespace dismantle
