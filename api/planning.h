#pragma once
// A plan as a request and as a run: the JSON body of POST /v1/scenes/{id}/plans, validated
// against the server's limits, and the one function that turns a scene plus a request into a
// disassembly graph (used by the server's workers and by `dismantle plan`).

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/geometry/body_geometry.h"
#include "core/graph/graph_builder.h"
#include "core/graph/task_runner.h"
#include "core/physics/stability.h"
#include "core/scene/scene.h"

namespace dismantle {

/// Bounds a server puts on plan requests.
struct PlanLimits {
  int max_threads = 64;
  int64_t max_configurations = 1000000;
  double max_time_limit_s = 3600.0;
};

/// A validated plan request.
struct PlanRequest {
  Optimizations optimizations{true, true, true, true};
  int threads = 0;                       ///< 0: the server's default
  int64_t max_configurations = 1000000;  ///< clamped to PlanLimits::max_configurations
  double time_limit_s = 600.0;
  StabilityOptions stability;
};

/// Parses {"optimizations": ["A", ...] | "none" | "A+B", "threads", "max_configurations",
/// "time_limit_s", "stability": {...}}; every field optional; an empty body is the defaults.
/// Errors: kInvalidArgument naming each bad field ("/threads", "/stability/accuracy").
Result<PlanRequest> ParsePlanRequest(std::string_view json_text, const PlanLimits& limits);

/// The request with every field explicit (stored with the job, parsed again by the worker).
std::string PlanRequestToJson(const PlanRequest& request);

/// Demonstrations given as body ids to body indices. Every id must name a movable body, at most
/// once per demonstration. Errors: kInvalidArgument at "<prefix>/<d>/<k>".
Result<std::vector<std::vector<int>>> DemonstrationIndices(const Scene& scene,
                                                           const std::vector<std::vector<int>>& ids,
                                                           const std::string& prefix);

/// The options the contact geometry of a plan with `request` is built with.
GeometryOptions PlanGeometryOptions(const PlanRequest& request);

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
                           const CancelToken& cancel = CancelToken());

/// The progress as JSON: {"level", "levels", "evaluated", "stable", "attempts", "elapsed_s"}.
std::string PlanProgressToJson(const PlanProgress& progress);

}  // namespace dismantle
