#pragma once
// A plan request as JSON: the body of POST /v1/scenes/{id}/plans, validated against the
// server's limits, into the core's PlanRequest (core/planning/plan.h runs it), and a plan's
// progress as JSON.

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
#include "core/planning/plan.h"
#include "core/scene/scene.h"

namespace dismantle {

/// Bounds a server puts on plan requests.
struct PlanLimits {
  int max_threads = 64;
  int64_t max_configurations = 1000000;
  double max_time_limit_s = 3600.0;
};

/// Parses {"goal": "graph" | "sequence" | "free" | "removable", "target": body id (free),
/// "from": [body ids] (removable: the configuration; default every movable body),
/// "motions": bool (sequence, free: every removal needs a motion too), "optimizations":
/// ["A", ...] | "none" | "A+B", "threads", "max_configurations", "time_limit_s",
/// "stability": {...}} for `scene`; every field optional but "target" with "free"; an empty body
/// is the defaults. Errors: kInvalidArgument naming each bad field ("/threads", "/target").
Result<PlanRequest> ParsePlanRequest(std::string_view json_text, const PlanLimits& limits,
                                     const Scene& scene);

/// The request with every field explicit, body indices as ids of `scene` (stored with the job,
/// parsed again by the worker).
std::string PlanRequestToJson(const PlanRequest& request, const Scene& scene);

/// Demonstrations given as body ids to body indices. Every id must name a movable body, at most
/// once per demonstration. Errors: kInvalidArgument at "<prefix>/<d>/<k>".
Result<std::vector<std::vector<int>>> DemonstrationIndices(const Scene& scene,
                                                           const std::vector<std::vector<int>>& ids,
                                                           const std::string& prefix);

/// The progress as JSON: {"level", "levels", "evaluated", "stable", "attempts", "elapsed_s"}.
std::string PlanProgressToJson(const PlanProgress& progress);

}  // namespace dismantle
