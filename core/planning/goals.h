#pragma once
// Questions answered without the whole graph: which bodies can come out now (removable), one
// complete sequence (sequence), and the fewest removals that free a body (free). Each search
// evaluates configurations with the same stability check as the graph, memoised by mask, with
// the plan's budgets, cancel, progress and counters. Body indices throughout (masks as in
// Algorithm 1); a configuration is stable only if its check says so (undecided is not).

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/common/verdict.h"
#include "core/geometry/body_geometry.h"
#include "core/geometry/contact_graph.h"
#include "core/graph/graph_builder.h"
#include "core/graph/task_runner.h"
#include "core/motion/removal.h"
#include "core/scene/scene.h"

namespace dismantle {

/// Whether body `body` (an index) has a non-destructive motion out of `configuration` (a mask
/// with it; the rest of it stays, with the fixed bodies and the ground). Errors: kCancelled
/// when `cancel` fires (the search is then truncated), others end the search.
using RemovalFn =
    std::function<Result<bool>(uint64_t configuration, int body, const CancelToken& cancel)>;

/// What a goal search needs: the scene's contacts and heights (for the order of removals), the
/// check, and the budgets.
struct GoalInput {
  const Scene* scene = nullptr;
  const SceneGeometry* geometry = nullptr;
  const ContactGraph* contact_graph = nullptr;
  StabilityFn stability;
  /// Sequence and free: when set, every removal must also have a motion (asked only for
  /// removals whose rest is stable, once per configuration and body).
  RemovalFn removal;
  int64_t max_configurations = 1000000;  ///< configurations evaluated before truncation
  double time_limit_s = 600.0;
};

/// A single body and the verdict of what is left without it.
struct BodyVerdict {
  int body = 0;  ///< index
  Verdict rest = Verdict::kUnstable;
};

struct RemovableResult {
  uint64_t from = 0;
  Verdict from_verdict = Verdict::kUnstable;  ///< the configuration itself
  std::vector<int> removable;                 ///< bodies whose rest is stable, ascending
  std::vector<BodyVerdict> verdicts;          ///< every body of `from`, ascending
  PlanCounters counters;
};

/// Which single bodies can be removed from `from` (a mask of movable bodies; 0: all of them)
/// leaving a stable rest; one level of the graph. The rests are checked in parallel batches.
/// Errors: kInvalidArgument for a mask with fixed or unknown bodies.
Result<RemovableResult> FindRemovable(const GoalInput& input, uint64_t from, TaskRunner& runner,
                                      const ProgressFn& progress = {},
                                      const CancelToken& cancel = CancelToken());

struct SequenceResult {
  bool found = false;
  std::vector<int> sequence;             ///< removal order, every body of the root once
  std::vector<uint64_t> configurations;  ///< root, then after each removal but the last
  /// With motions asked (RunSequence, request.motions): one removal per body of `sequence`.
  MotionPlan motions;
  int64_t motions_blocked = 0;  ///< removals with a stable rest refused for want of a motion
  std::string reason;           ///< not found: why, in words
  PlanCounters counters;
};

/// One complete disassembly sequence from the movable bodies, every configuration on the way
/// stable (the last body alone too): depth first with backtracking, children tried in the order
/// of RemovalOrder, dead ends memoised by mask. Not found (with counters) when none exists or a
/// budget ends the search (counters.truncated).
Result<SequenceResult> FindSequence(const GoalInput& input, TaskRunner& runner,
                                    const ProgressFn& progress = {},
                                    const CancelToken& cancel = CancelToken());

struct FreeResult {
  bool found = false;
  int target = 0;
  std::vector<int> removals;  ///< bodies to remove first, in order (fewest)
  /// With motions asked (RunFree, request.motions): the removals', then the target's.
  MotionPlan motions;
  int64_t motions_blocked = 0;  ///< removals with a stable rest refused for want of a motion
  std::string reason;           ///< not found: why, in words
  PlanCounters counters;
};

/// The fewest removals, through stable configurations, after which body `target` can be
/// removed leaving a stable rest (or is alone): breadth first over configurations.
/// Errors: kInvalidArgument when `target` is not a movable body.
Result<FreeResult> FindFewestRemovals(const GoalInput& input, int target, TaskRunner& runner,
                                      const ProgressFn& progress = {},
                                      const CancelToken& cancel = CancelToken());

/// The order in which the bodies of `mask` are tried for removal: bodies with nothing of the
/// configuration resting on them first, then higher ones (mass centre height), then those with
/// fewer contacts; ties by index.
std::vector<int> RemovalOrder(const Scene& scene, const SceneGeometry& geometry,
                              const ContactGraph& contacts, uint64_t mask);

/// The order in which FindFewestRemovals tries removals from `mask`: the bodies above `target`
/// through contacts (what rests on it, what rests on those, ...) first, each part in
/// RemovalOrder; the target itself is left out.
std::vector<int> FreeOrder(const Scene& scene, const SceneGeometry& geometry,
                           const ContactGraph& contacts, uint64_t mask, int target);

}  // namespace dismantle
