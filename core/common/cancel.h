#pragma once
// Cooperative cancellation shared between a caller and long-running core work.

#include <atomic>
#include <memory>

namespace dismantle {

/// A copyable handle on one cancellation flag. Copies share the flag; a default-constructed
/// token is never cancelled unless Cancel() is called on it or one of its copies.
class CancelToken {
 public:
  CancelToken() : flag_(std::make_shared<std::atomic<bool>>(false)) {}

  /// Requests cancellation; work that polls this token stops at its next check.
  void Cancel() const { flag_->store(true, std::memory_order_relaxed); }

  /// True once Cancel() has been called on this token or a copy.
  bool cancelled() const { return flag_->load(std::memory_order_relaxed); }

 private:
  std::shared_ptr<std::atomic<bool>> flag_;
};

}  // namespace dismantle
