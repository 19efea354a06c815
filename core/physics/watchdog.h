#pragma once
// The wall-time budget and the cancel token of one integration attempt, polled from inside the
// integrator (force evaluations, Newton matrices).

#include <chrono>

#include "core/common/cancel.h"

namespace dismantle {

/// Thrown from inside the integrator to abandon an attempt; caught by the attempt.
struct Abort {
  bool cancelled = false;
};

class Watchdog {
 public:
  Watchdog(const CancelToken& cancel, double max_wall_s)
      : cancel_(cancel),
        deadline_(std::chrono::steady_clock::now() +
                  std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                      std::chrono::duration<double>(max_wall_s))) {}

  /// Throws Abort when cancelled or past the deadline. Simbody may catch what is thrown from a
  /// force and rethrow its own exception, so the reason is also remembered here.
  void Check() const {
    if (cancel_.cancelled()) {
      cancelled_ = true;
      throw Abort{true};
    }
    if (std::chrono::steady_clock::now() > deadline_) {
      expired_ = true;
      throw Abort{false};
    }
  }
  bool cancelled() const { return cancelled_; }
  bool expired() const { return expired_; }

 private:
  mutable bool cancelled_ = false;
  mutable bool expired_ = false;
  CancelToken cancel_;
  std::chrono::steady_clock::time_point deadline_;
};

}  // namespace dismantle
