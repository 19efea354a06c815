#include "api/heavy_work.h"

#include <chrono>

namespace dismantle::api {

HeavyWork::HeavyWork(HeavyWorkLimits limits) : limits_(limits) {}

HeavyWork::~HeavyWork() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  wake_.notify_all();
  if (watcher_.joinable()) watcher_.join();
}

HeavyWork::Ticket::Ticket(Ticket&& other) noexcept
    : owner_(other.owner_), token_(other.token_), id_(other.id_) {
  other.owner_ = nullptr;
}

HeavyWork::Ticket::~Ticket() {
  if (owner_ != nullptr) owner_->End(id_);
}

std::optional<HeavyWork::Ticket> HeavyWork::Begin(std::function<bool()> client_gone) {
  std::lock_guard<std::mutex> lock(mu_);
  if (static_cast<int>(running_.size()) >= limits_.max_concurrent) {
    ++refused_;
    return std::nullopt;
  }
  const CancelToken token = CancelToken().WithDeadline(
      CancelToken::Clock::now() + std::chrono::duration_cast<CancelToken::Clock::duration>(
                                      std::chrono::duration<double>(limits_.time_limit_s)));
  const uint64_t id = next_id_++;
  running_.push_back({id, token, std::move(client_gone)});
  if (!watcher_.joinable())
    watcher_ = std::thread([this] {
      Watch();
    });
  wake_.notify_all();
  return Ticket(this, token, id);
}

void HeavyWork::End(uint64_t id) {
  std::lock_guard<std::mutex> lock(mu_);
  running_.remove_if([id](const Watched& w) {
    return w.id == id;
  });
}

void HeavyWork::Watch() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    if (running_.empty()) {
      wake_.wait(lock, [this] {
        return stopping_ || !running_.empty();
      });
      continue;
    }
    // The probes run under the lock: a ticket (and the connection its probe reads) cannot end
    // meanwhile.
    for (Watched& w : running_) {
      if (!w.token.cancelled() && w.client_gone && w.client_gone()) {
        w.token.Cancel();
        ++abandoned_;
      }
    }
    wake_.wait_for(lock, std::chrono::milliseconds(50));
  }
}

int64_t HeavyWork::refused() const {
  std::lock_guard<std::mutex> lock(mu_);
  return refused_;
}

int64_t HeavyWork::abandoned() const {
  std::lock_guard<std::mutex> lock(mu_);
  return abandoned_;
}

}  // namespace dismantle::api
