#include "core/planning/motions.h"

namespace dismantle {

RemovalOptions MotionOptions(const MotionRequest& request) {
  RemovalOptions options;
  options.seed = request.seed;
  options.rrt_time_limit_s = request.time_limit_s;
  return options;
}

Result<MotionPlan> RunMotionJob(const Scene& scene, const MotionRequest& request,
                                TaskRunner& runner, const CancelToken& cancel) {
  return PlanRemovalSequence(scene, nullptr, request.sequence, MotionOptions(request), runner,
                             cancel);
}

}  // namespace dismantle
