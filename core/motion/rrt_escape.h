#pragma once
// The targetless RRT of a removal (OMPL geometric::RRT in SE(3)); internal to core/motion.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/motion/collision_world.h"
#include "core/motion/removal.h"

namespace dismantle {

/// What the RRT found.
struct RrtOutcome {
  bool found = false;
  std::vector<Pose> path;  ///< from the start pose to a clear pose, re-validated finely
  int64_t samples = 0;
  int attempts = 0;
  std::string reason;  ///< when not found
};

/// Plans an escape of the moving body of `world` with resolved `options`. `separations` are the
/// directions tried, in order, for the first contact-tolerance step that leaves the start
/// contacts (the RRT starts strictly collision-free there). Errors: kInternal if OMPL throws,
/// kCancelled.
Result<RrtOutcome> PlanEscapeRrt(const CollisionWorld& world, const RemovalOptions& options,
                                 const std::vector<Eigen::Vector3d>& separations,
                                 const CancelToken& cancel);

/// True if every pose along the path, interpolated so that no point of the body moves more than
/// `step` between checks, is collision-free (the first pose may be in start contact: the first
/// segment is checked from `skip` of travel on).
bool PathIsCollisionFree(const CollisionWorld& world, const std::vector<Pose>& path, double step,
                         double skip);

/// |dp| + radius * rotation angle between two poses.
double PoseDistance(const Pose& a, const Pose& b, double radius);

/// Interpolates between two poses (linear position, slerp rotation), u in [0, 1].
Pose InterpolatePose(const Pose& a, const Pose& b, double u);

}  // namespace dismantle
