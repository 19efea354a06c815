#pragma once
// A motion job as JSON: the body of POST /v1/graphs/{id}/motions, validated into the core's
// MotionRequest (core/planning/motions.h runs it), and its result document.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/graph/task_runner.h"
#include "core/planning/motions.h"
#include "core/scene/scene.h"

namespace dismantle {

/// Parses {"sequence": [ids], "seed", "threads", "time_limit_s"}, every field optional.
/// Errors: kInvalidArgument naming each bad field.
Result<MotionRequest> ParseMotionRequest(std::string_view json_text, int max_threads);

/// The request with every field explicit.
std::string MotionRequestToJson(const MotionRequest& request);

/// Checks the sequence against `scene`: known, movable, each body once ("/sequence/i").
Result<bool> ValidateMotionSequence(const Scene& scene, const std::vector<int>& sequence);

/// The result document of a motion job: {"steps": [...], "complete", ...}.
std::string MotionResultToJson(const MotionPlan& plan, const MotionRequest& request);

}  // namespace dismantle
