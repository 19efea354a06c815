#pragma once
// A motion job as core code: removal motions for a sequence of bodies (straight lines, then the
// targetless RRT of core/motion), with the request's seed and budget.

#include <cstdint>
#include <vector>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/graph/task_runner.h"
#include "core/motion/removal.h"
#include "core/scene/scene.h"

namespace dismantle {

/// A validated motion request.
struct MotionRequest {
  std::vector<int> sequence;  ///< body ids in removal order; empty: the graph's first sequence
  uint32_t seed = 1;
  int threads = 0;            ///< 0: the process's default
  double time_limit_s = 5.0;  ///< RRT budget per removal
  /// Budget of the whole job (all removals); the job fails when it runs out.
  double total_time_limit_s = 600.0;
};

/// The removal options of a request (the rest at their defaults).
RemovalOptions MotionOptions(const MotionRequest& request);

/// Plans the removals of request.sequence from `scene`.
/// Errors: those of the motion planner; kCancelled when `cancel` fires.
Result<MotionPlan> RunMotionJob(const Scene& scene, const MotionRequest& request,
                                TaskRunner& runner, const CancelToken& cancel = CancelToken());

}  // namespace dismantle
