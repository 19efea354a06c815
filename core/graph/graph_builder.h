#pragma once
// Algorithm 1 of the paper: the disassembly graph of all stable configurations reachable from
// the root, with optimizations A (demonstration prefixes), B (precedence rule), C (clusters,
// solved separately and merged; cluster stability memoised across the graph) and D (parallel
// checks). Each configuration is evaluated at most once.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/common/verdict.h"
#include "core/geometry/contact_graph.h"
#include "core/graph/disassembly_graph.h"
#include "core/graph/task_runner.h"

namespace dismantle {

/// Which optimizations are on. As in the paper, D (parallel checks) clusters too: it implies C.
struct Optimizations {
  bool a = false;
  bool b = false;
  bool c = false;
  bool d = false;

  /// "none", or the letters joined by "+" ("A+B+C+D").
  std::string ToString() const;
};

/// Parses "none", "A", "B,C", "A+B+D", "ABCD" (case-insensitive).
/// Errors: kInvalidArgument naming `pointer`.
Result<Optimizations> ParseOptimizations(const std::string& text, const std::string& pointer);

/// Decides by simulation whether configuration `mask` is stable; called from several threads at
/// once when D is on. Returning kCancelled stops the search (truncated). An undecided
/// configuration is not stable: it is left out of the graph and counted as undecided.
using StabilityFn = std::function<Result<Verdict>(uint64_t mask, const CancelToken& cancel)>;

/// The problem: the root (all movable bodies, as a mask of body indices), the demonstrations
/// (body indices in assembly order) and the contact graph (needed by C and D).
struct PlanInput {
  uint64_t root = 0;
  std::vector<std::vector<int>> demonstrations;
  const ContactGraph* contact_graph = nullptr;
};

/// Budgets and switches of one plan.
struct PlanOptions {
  Optimizations optimizations;
  /// Configurations the search may evaluate (stable or not) before it stops, truncated.
  int64_t max_configurations = 1000000;
  /// Wall-time budget, seconds.
  double time_limit_s = 600.0;
};

/// Counters of one plan, the columns of Table I.
struct PlanCounters {
  double wall_seconds = 0.0;
  int64_t attempts = 0;         ///< simulations started
  int64_t fully_simulated = 0;  ///< simulations that ran to the end (found stable)
  int64_t decided_by_a = 0;
  int64_t decided_by_b = 0;
  int64_t decided_by_c = 0;  ///< merged from clusters, stable or not, without simulation
  /// Checks (counted in attempts) that the static-equilibrium certificate decided unstable
  /// without simulating; filled in by core/planning.
  int64_t decided_by_statics = 0;
  /// Checks (counted in attempts) answered by verdicts remembered from an earlier run, without
  /// simulating; filled in by core/planning.
  int64_t remembered = 0;
  int64_t evaluated = 0;  ///< configurations decided, stable or not
  int64_t stable_configurations = 0;
  /// Configurations evaluated whose check (or one of whose clusters' checks) was undecided;
  /// they are treated as not stable.
  int64_t undecided = 0;
  /// The first kMaxListedUndecided of them, in the order they were evaluated.
  std::vector<uint64_t> undecided_configurations;
  static constexpr size_t kMaxListedUndecided = 100;
  std::string sequences = "0";  ///< exact, decimal
  bool truncated = false;
  std::string truncated_reason;
};

/// Progress after each batch of checks.
struct PlanProgress {
  int level = 0;   ///< bodies removed in the level being evaluated
  int levels = 0;  ///< number of levels (bodies in the root)
  int64_t evaluated = 0;
  int64_t stable = 0;
  int64_t attempts = 0;
  double elapsed_s = 0.0;
};
using ProgressFn = std::function<void(const PlanProgress&)>;

/// The result: the graph, its counters and the clusters of the root.
struct PlanResult {
  DisassemblyGraph graph;
  PlanCounters counters;
  std::vector<uint64_t> root_clusters;
};

/// Builds the disassembly graph. Truncation (budget, time limit, cancel) is not an error: the
/// result holds what was found and says why it stopped.
/// Errors: kInvalidArgument for a bad input (empty root, demonstrations naming bodies outside
/// it, C without a contact graph); errors of `stability` other than kCancelled.
Result<PlanResult> BuildDisassemblyGraph(const PlanInput& input, const StabilityFn& stability,
                                         const PlanOptions& options, TaskRunner& runner,
                                         const ProgressFn& progress = {},
                                         const CancelToken& cancel = CancelToken());

}  // namespace dismantle
