#pragma once
// JSON of removal motions (core/motion): `{"steps": [...]}`, one object per removal step.
// Shared by the CLI (`dismantle motion --json`) and, later, the server.

#include <string>

#include "core/motion/removal.h"

namespace dismantle {

/// One step as a JSON object. Found: {"body", "found": true, "method": "straight"|"rrt",
/// "direction": [x, y, z] (straight lines only), "path": [{"t", "position": [x, y, z],
/// "orientation": [w, x, y, z]}], "length", "planning_time_s", "directions_tried",
/// "rrt_samples"}. Not found: {"body", "found": false, "reason", "blocked_by": [ids],
/// "blocked_by_ground", "directions_tried", "rrt_samples", "planning_time_s"}. "t" is seconds
/// at the plan's nominal speed (no point of the body moves faster), "length" metres of
/// |dp| + radius * angle.
std::string RemovalResultToJson(const RemovalResult& step, int indent = -1);

/// The plan: {"steps": [...], "complete", "planning_time_s", "nominal_speed"}.
std::string MotionPlanToJson(const MotionPlan& plan, double nominal_speed, int indent = -1);

}  // namespace dismantle
