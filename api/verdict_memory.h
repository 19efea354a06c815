#pragma once
// Remembered stability checks over the store (item "verdicts remembered"): a plan restarted
// after a crash, or planned again with other optimizations or another goal, does not simulate
// a configuration it has simulated before. Checks are deterministic, so the verdicts are keyed
// by what decides a check: the scene's geometry (its document without names, ids and
// demonstrations), the geometry options and the stability options, plus a version that changes
// whenever the physics does.

#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "core/planning/check_services.h"
#include "core/planning/plan.h"
#include "db/store.h"

namespace dismantle::api {

/// The version of the stability check that every check key carries ("dismantle-check-N"). It
/// changes whenever a change to the check may change a verdict (tests/api/verdict_memory_test.cc
/// pins the verdicts it names).
std::string_view CheckVersion();

/// The check key of a plan with `request` on the stored scene document `scene_json`: a SHA-256
/// hex string. Two uploads of the same scene share it; another stability option does not.
/// Errors: kInternal if `scene_json` is not JSON (a corrupt row).
Result<std::string> CheckKey(const std::string& scene_json, const PlanRequest& request);

/// The verdicts of one check key, loaded from the store once and written back in batches.
class StoredVerdicts final : public CheckMemory {
 public:
  /// Names `key` for scene `scene_id` (its verdicts stay while a scene names it) and reads
  /// every verdict remembered under it. Errors: the store's.
  static Result<std::unique_ptr<StoredVerdicts>> Load(db::Store& store, const std::string& scene_id,
                                                      std::string key);
  /// Writes what is still pending (a write that fails loses only work: it is checked again).
  ~StoredVerdicts() override;

  std::optional<CheckOutcome> Recall(uint64_t mask) override;
  /// Keeps `outcome` (not an undecided one) and writes the pending ones when 64 have gathered
  /// or a second has passed since the last write.
  void Remember(uint64_t mask, const CheckOutcome& outcome) override;
  /// Writes the pending verdicts now. Errors: the store's (they stay pending).
  Result<void> Flush();

  size_t size() const;
  const std::string& key() const { return key_; }

 private:
  StoredVerdicts(db::Store& store, std::string key) : store_(store), key_(std::move(key)) {}

  db::Store& store_;
  const std::string key_;
  mutable std::mutex mu_;
  std::unordered_map<uint64_t, CheckOutcome> known_;
  std::vector<db::StoredVerdict> pending_;
  std::chrono::steady_clock::time_point last_flush_ = std::chrono::steady_clock::now();
  std::mutex flush_mu_;  // one write at a time, outside mu_
};

}  // namespace dismantle::api
