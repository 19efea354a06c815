#pragma once
// A motion job: the JSON body of POST /v1/graphs/{id}/motions, validated, and the run that turns
// a scene and a removal sequence into removal motions (used by the server's workers).

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/graph/task_runner.h"
#include "core/scene/scene.h"

namespace dismantle {

/// A validated motion request.
struct MotionRequest {
  std::vector<int> sequence;  ///< body ids in removal order; empty: the graph's first sequence
  uint32_t seed = 1;
  int threads = 0;            ///< 0: the server's default
  double time_limit_s = 5.0;  ///< RRT budget per removal
};

/// Parses {"sequence": [ids], "seed", "threads", "time_limit_s"}, every field optional.
/// Errors: kInvalidArgument naming each bad field.
Result<MotionRequest> ParseMotionRequest(std::string_view json_text, int max_threads);

/// The request with every field explicit.
std::string MotionRequestToJson(const MotionRequest& request);

/// Checks the sequence against `scene`: known, movable, each body once ("/sequence/i").
Result<bool> ValidateMotionSequence(const Scene& scene, const std::vector<int>& sequence);

/// Plans the removals and returns the result document {"steps": [...], "complete", ...}.
/// Errors: those of the motion planner; kCancelled when `cancel` fires.
Result<std::string> RunMotionJob(const Scene& scene, const MotionRequest& request,
                                 TaskRunner& runner, const CancelToken& cancel = CancelToken());

}  // namespace dismantle
