#pragma once
// A plan as core code: what is asked (goal, optimizations, budgets, stability options) and the
// runs that answer it on a scene. Orchestration only: the geometry, the contact graph, the
// stability check as the search's StabilityFn, and the search. api/ turns JSON into these
// calls; the server, the CLI, tests and benches call them.

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/geometry/body_geometry.h"
#include "core/graph/graph_builder.h"
#include "core/graph/task_runner.h"
#include "core/physics/stability.h"
#include "core/planning/check_services.h"
#include "core/planning/goals.h"
#include "core/scene/scene.h"

namespace dismantle {

/// What a plan answers.
enum class PlanGoal {
  kGraph,      ///< every stable configuration and removal (Algorithm 1)
  kSequence,   ///< one complete sequence through stable configurations
  kFree,       ///< the fewest removals after which one body can come out
  kRemovable,  ///< which single bodies can come out of a configuration now
};

/// "graph", "sequence", "free", "removable".
const char* PlanGoalName(PlanGoal goal);
/// Errors: kInvalidArgument naming `pointer`.
Result<PlanGoal> ParsePlanGoal(const std::string& text, const std::string& pointer);

/// A validated plan request.
struct PlanRequest {
  PlanGoal goal = PlanGoal::kGraph;
  /// kFree: the body index to free. kRemovable: the configuration (mask of body indices;
  /// 0: every movable body).
  int target = -1;
  uint64_t from = 0;
  /// kSequence, kFree: every removal must also have a non-destructive motion (straight lines,
  /// then the RRT, at most motion_time_limit_s each); the motions found come with the result.
  bool motions = false;
  double motion_time_limit_s = 5.0;
  Optimizations optimizations{true, true, true, true};
  int threads = 0;                       ///< 0: the process's default
  int64_t max_configurations = 1000000;  ///< configurations evaluated before truncation
  double time_limit_s = 600.0;
  StabilityOptions stability;
};

/// True if a plan with `request` checks every child of each stable configuration (the graph
/// without optimizations A, B and C, Algorithm 1): its children can be checked before it asks.
bool ChecksEveryChildOfStable(const PlanRequest& request);

/// The options the contact geometry of a plan with `request` is built with.
GeometryOptions PlanGeometryOptions(const PlanRequest& request);

/// The token that bounds a plan's preparation (its contact graph): `cancel` with the request's
/// time limit as a deadline.
CancelToken PreparationToken(const PlanRequest& request, const CancelToken& cancel);

/// Counts of a plan's checks kept by MakeStabilityFn.
struct CheckCounts {
  std::atomic<int64_t> decided_by_statics{0};  ///< the static-equilibrium certificate decided
  std::atomic<int64_t> remembered{0};          ///< answered by services.memory
};

/// The stability check as a search's StabilityFn: the verdict services.memory remembers, else
/// that of services.remote, else CheckStability on `geometry`; a new outcome is told to
/// services.memory. `counts`, if given, counts as CheckCounts says. `services.memory` must
/// outlive the function.
StabilityFn MakeStabilityFn(const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                            const StabilityOptions& options,
                            std::shared_ptr<CheckCounts> counts = nullptr,
                            CheckServices services = {});

/// Builds the geometry and contact graph of `scene` and runs Algorithm 1 with `request`.
/// `demonstrations` are body indices. Errors: those of BuildDisassemblyGraph and of the
/// geometry; a cancel is not an error (the result is truncated).
Result<PlanResult> RunPlan(const Scene& scene, const std::vector<std::vector<int>>& demonstrations,
                           const PlanRequest& request, TaskRunner& runner,
                           const ProgressFn& progress = {},
                           const CancelToken& cancel = CancelToken());

/// As above, on `geometry` already built for `scene` with PlanGeometryOptions(request) (a
/// server's GeometryCache keeps it between plans). Precondition: `geometry` is not null and has
/// one entry per body of `scene`.
Result<PlanResult> RunPlan(const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                           const std::vector<std::vector<int>>& demonstrations,
                           const PlanRequest& request, TaskRunner& runner,
                           const ProgressFn& progress = {},
                           const CancelToken& cancel = CancelToken(),
                           const CheckServices& services = {});

/// The other goals, one entry point each, on prepared geometry (see RunPlan): the contact graph
/// and the check are wired as for the graph, and request.max_configurations, time_limit_s
/// bound the search. kRemovable searches from request.from, kFree frees request.target.
Result<RemovableResult> RunRemovable(const Scene& scene,
                                     std::shared_ptr<const SceneGeometry> geometry,
                                     const PlanRequest& request, TaskRunner& runner,
                                     const ProgressFn& progress = {},
                                     const CancelToken& cancel = CancelToken(),
                                     const CheckServices& services = {});
Result<SequenceResult> RunSequence(const Scene& scene,
                                   std::shared_ptr<const SceneGeometry> geometry,
                                   const PlanRequest& request, TaskRunner& runner,
                                   const ProgressFn& progress = {},
                                   const CancelToken& cancel = CancelToken(),
                                   const CheckServices& services = {});
Result<FreeResult> RunFree(const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                           const PlanRequest& request, TaskRunner& runner,
                           const ProgressFn& progress = {},
                           const CancelToken& cancel = CancelToken(),
                           const CheckServices& services = {});

}  // namespace dismantle
