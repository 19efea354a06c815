#pragma once
// Where a plan's stability checks are answered besides CheckStability on this thread: verdicts
// remembered from earlier runs (a store keeps them across plans and restarts), and checks run
// by other processes. core/ defines the seams; api/ and server/ implement them over the store.

#include <cstdint>
#include <functional>
#include <optional>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/common/verdict.h"

namespace dismantle {

/// What a check answered: its verdict, and whether the static-equilibrium certificate decided
/// it without simulating.
struct CheckOutcome {
  Verdict verdict = Verdict::kUndecided;
  bool decided_by_statics = false;
};

/// Verdicts remembered for one (scene geometry, stability options): the checks are
/// deterministic, so a remembered outcome is the outcome. Thread-safe.
class CheckMemory {
 public:
  virtual ~CheckMemory() = default;
  /// The remembered outcome of configuration `mask`, if any.
  virtual std::optional<CheckOutcome> Recall(uint64_t mask) = 0;
  /// Remembers a check's outcome (undecided outcomes may be dropped: they can depend on a
  /// budget).
  virtual void Remember(uint64_t mask, const CheckOutcome& outcome) = 0;
};

/// Runs the check of `mask` somewhere else and returns its outcome. Errors: kCancelled when
/// `cancel` fires, or the failure of the check.
using RemoteCheckFn = std::function<Result<CheckOutcome>(uint64_t mask, const CancelToken& cancel)>;

/// The services of one plan's checks; empty members are not used.
struct CheckServices {
  CheckMemory* memory = nullptr;  ///< consulted first, told every new outcome
  RemoteCheckFn remote;           ///< runs the checks instead of CheckStability here
};

}  // namespace dismantle
