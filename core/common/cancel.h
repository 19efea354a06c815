#pragma once
// Cooperative cancellation shared between a caller and long-running core work.

#include <atomic>
#include <chrono>
#include <memory>

namespace dismantle {

/// A copyable handle on one cancellation flag, optionally with a deadline. Copies share the
/// flag; a default-constructed token is never cancelled unless Cancel() is called on it or one
/// of its copies.
class CancelToken {
 public:
  using Clock = std::chrono::steady_clock;

  CancelToken() : flag_(std::make_shared<std::atomic<bool>>(false)) {}

  /// Requests cancellation; work that polls this token stops at its next check.
  void Cancel() const { flag_->store(true, std::memory_order_relaxed); }

  /// True once Cancel() has been called on this token or a copy, or the deadline has passed.
  bool cancelled() const {
    if (flag_->load(std::memory_order_relaxed)) return true;
    return has_deadline_ && Clock::now() >= deadline_;
  }

  /// True if the deadline (not an explicit Cancel) is what stops the work.
  bool expired() const { return has_deadline_ && Clock::now() >= deadline_; }

  /// A token sharing this one's flag that also expires at `deadline` (the earlier one wins).
  CancelToken WithDeadline(Clock::time_point deadline) const {
    CancelToken child = *this;
    if (!child.has_deadline_ || deadline < child.deadline_) child.deadline_ = deadline;
    child.has_deadline_ = true;
    return child;
  }

 private:
  std::shared_ptr<std::atomic<bool>> flag_;
  bool has_deadline_ = false;
  Clock::time_point deadline_{};
};

}  // namespace dismantle
