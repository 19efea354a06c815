// The stability check as a pipeline: the configuration's bodies, their islands, and for each
// island one integration attempt after another (simulate.h) until one decides. No Simbody here.
#include "core/physics/stability.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "core/physics/body_model.h"
#include "core/physics/islands.h"
#include "core/physics/simulate.h"
#include "core/physics/statics.h"

namespace dismantle {
namespace {

// Bodies whose world boxes are within this fraction of the reference length touch.
constexpr double kTouchFraction = 1e-3;

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Adds the cost of `part` to `total` (its counters and speeds; not its verdict).
void AddCost(const StabilityReport& part, StabilityReport* total) {
  total->max_linear_speed = std::max(total->max_linear_speed, part.max_linear_speed);
  total->max_angular_speed = std::max(total->max_angular_speed, part.max_angular_speed);
  total->steps += part.steps;
  total->realizations += part.realizations;
  total->jacobians += part.jacobians;
  total->jacobian_realizations += part.jacobian_realizations;
  total->factorizations += part.factorizations;
  total->attempts += part.attempts;
  total->band_newton = total->band_newton || part.band_newton;
  total->simulated_time = part.simulated_time;
}

void AddAudit(const JacobianAudit& part, JacobianAudit* total) {
  if (total == nullptr) return;
  total->compared += part.compared;
  total->fallbacks += part.fallbacks;
  total->max_error = std::max(total->max_error, part.max_error);
  total->realizations += part.realizations;
}

// One island: the first attempt with the options as given, then each fallback while the last
// attempt could not decide. Every attempt gets half of what is left of the wall-time budget,
// the last one all of it, so an attempt that runs out still leaves time for the next.
Result<StabilityReport> DecideIsland(const Scene& scene, const SceneGeometry& geometry,
                                     uint64_t mask, const StabilityOptions& options,
                                     const CancelToken& cancel, JacobianAudit* audit,
                                     double wall_budget_s) {
  const auto start = std::chrono::steady_clock::now();
  const std::vector<StabilityFallback>& fallbacks = StabilityFallbacks();
  const int tries = 1 + std::min<int>(options.max_fallbacks, static_cast<int>(fallbacks.size()));
  StabilityReport total;
  std::vector<std::string> failures;
  StabilityOptions attempt = options;
  for (int k = 0; k < tries; ++k) {
    if (k > 0) fallbacks[k - 1].apply(&attempt);
    const double left = wall_budget_s - SecondsSince(start);
    if (left <= 0.0) break;
    attempt.max_wall_time_s = k + 1 < tries ? left / 2.0 : left;
    JacobianAudit part_audit;
    auto r = SimulateOnce(scene, geometry, mask, attempt, cancel, audit ? &part_audit : nullptr);
    if (!r) return r;
    AddAudit(part_audit, audit);
    AddCost(*r, &total);
    if (r->verdict != Verdict::kUndecided) {
      total.verdict = r->verdict;
      total.stable = r->stable;
      total.first_mover = r->first_mover;
      total.reason = r->reason;
      if (k > 0) total.fallback = fallbacks[k - 1].name;
      total.wall_time = SecondsSince(start);
      return total;
    }
    failures.push_back((k == 0 ? std::string("as given") : std::string(fallbacks[k - 1].name)) +
                       ": " + r->reason);
  }
  total.verdict = Verdict::kUndecided;
  total.stable = false;
  total.reason = "could not decide";
  for (size_t k = 0; k < failures.size(); ++k)
    total.reason += (k == 0 ? " (" : "; ") + failures[k];
  if (!failures.empty()) total.reason += ")";
  total.wall_time = SecondsSince(start);
  return total;
}

// The certificate of one island (statics.h): true when it proved the island unstable, and
// `report` then says so. Its cost is counted either way; a solver failure decides nothing.
Result<bool> StaticsDecide(const Scene& scene, const SceneGeometry& geometry, uint64_t island,
                           const StabilityOptions& options, StabilityReport* report) {
  auto statics = CheckStatics(scene, geometry, island, options);
  if (!statics) return tl::unexpected(statics.error());
  report->statics_seconds += statics->seconds;
  ++report->statics_programs;
  report->statics_rows = std::max(report->statics_rows, statics->rows);
  report->statics_columns = std::max(report->statics_columns, statics->columns);
  if (statics->outcome != StaticsOutcome::kInfeasible) return false;
  report->verdict = Verdict::kUnstable;
  report->decided_by_statics = true;
  std::string ids;
  for (int index : statics->unbalanced)
    ids += (ids.empty() ? "" : ", ") + std::to_string(scene.bodies[index].id);
  report->first_mover =
      statics->unbalanced.empty() ? -1 : scene.bodies[statics->unbalanced.front()].id;
  char residual[32];
  std::snprintf(residual, sizeof(residual), "%.3g", statics->residual);
  report->reason = "no static equilibrium: no contact forces balance bodies " + ids +
                   " (smallest imbalance " + residual + " of their weights)";
  return true;
}

// Bodies that do not touch do not interact until one of them moves, and a configuration is
// stable only if nothing moves: each island is checked alone, in order, until one falls.
// Checked together, an island would also share the integrator's error norm with the others (an
// RMS over all coordinates) and be integrated more loosely than alone; apart, the verdict of an
// island is the same with or without optimization C. An undecided island does not stop the
// others: one that falls still decides the configuration.
Result<StabilityReport> RunCheck(const Scene& scene, const SceneGeometry& geometry, uint64_t mask,
                                 const StabilityOptions& options, const CancelToken& cancel,
                                 JacobianAudit* audit) {
  if (auto ok = options.Validate("/stability"); !ok) return tl::unexpected(ok.error());
  if (geometry.bodies.size() != scene.bodies.size()) {
    return Fail(ErrorCode::kInvalidArgument, "geometry does not belong to the scene");
  }
  const auto start = std::chrono::steady_clock::now();
  const std::vector<BodyModel> bodies = MakeBodyModels(scene, geometry, mask, options);
  std::vector<uint64_t> islands =
      Islands(bodies, GivenPoses(bodies), kTouchFraction * ReferenceLength(geometry));
  if (islands.empty()) islands.push_back(mask);

  StabilityReport report;
  report.verdict = Verdict::kStable;
  std::vector<std::string> fallbacks;
  std::string undecided;
  for (uint64_t island : islands) {
    const uint64_t checked = islands.size() > 1 ? island : mask;
    if (options.statics_certificate == 1) {
      auto proved = StaticsDecide(scene, geometry, checked, options, &report);
      if (!proved) return tl::unexpected(proved.error());
      if (*proved) break;
    }
    auto r = DecideIsland(scene, geometry, checked, options, cancel, audit,
                          options.max_wall_time_s - SecondsSince(start));
    if (!r) return r;
    AddCost(*r, &report);
    if (!r->fallback.empty()) fallbacks.push_back(r->fallback);
    if (r->verdict == Verdict::kUnstable) {
      report.verdict = Verdict::kUnstable;
      report.first_mover = r->first_mover;
      report.reason = r->reason;
      break;
    }
    if (r->verdict == Verdict::kUndecided && undecided.empty()) undecided = r->reason;
  }
  if (report.verdict != Verdict::kUnstable && !undecided.empty()) {
    report.verdict = Verdict::kUndecided;
    report.reason = undecided;
  }
  report.stable = report.verdict == Verdict::kStable;
  for (size_t k = 0; k < fallbacks.size(); ++k)
    report.fallback += (k == 0 ? "" : ", ") + fallbacks[k];
  report.wall_time = SecondsSince(start);
  return report;
}

}  // namespace

Result<StabilityReport> CheckStability(const Scene& scene, const SceneGeometry& geometry,
                                       uint64_t mask, const StabilityOptions& options,
                                       const CancelToken& cancel) {
  return RunCheck(scene, geometry, mask, options, cancel, nullptr);
}

const std::vector<StabilityFallback>& StabilityFallbacks() {
  static const std::vector<StabilityFallback> kFallbacks = {
      {"bdf_max_order=5",
       [](StabilityOptions* o) {
         o->bdf_max_order = 5;
       }},
      {"transition_velocity x10",
       [](StabilityOptions* o) {
         o->transition_velocity = std::min(1.0, 10.0 * o->transition_velocity);
       }},
  };
  return kFallbacks;
}

Result<StabilityReport> CheckStabilityAudited(const Scene& scene, const SceneGeometry& geometry,
                                              uint64_t mask, const StabilityOptions& options,
                                              JacobianAudit* audit) {
  *audit = JacobianAudit();
  return RunCheck(scene, geometry, mask, options, CancelToken(), audit);
}

}  // namespace dismantle
