#pragma once
// Non-destructive removal motions (paper §V): straight lines along candidate directions first,
// then a targetless RRT in SE(3) whose goal is "the body's box is clear of the rest".
//
// Contact policy (touching counts as collision in FCL, and CAD parts overlap by 1e-4..1e-3 of
// their size): obstacles within `contact_tolerance` of the moving body in its start pose are
// start contacts. The first `contact_tolerance` of every motion is not checked against anything:
// every other obstacle is farther than that, so no point of the body can reach it, and the start
// contacts may be touching or overlapping. From there on every pose is checked against
// everything. A line or path therefore separates from its start contacts within
// `contact_tolerance` or is blocked by them. Parts are never shrunk.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/graph/task_runner.h"
#include "core/motion/collision_world.h"
#include "core/scene/pose.h"
#include "core/scene/scene.h"

namespace dismantle {

/// Options of a removal. Lengths in metres; 0 means automatic where noted.
struct RemovalOptions {
  /// Start-contact tolerance; 0: 1e-3 of the median body size, at least 1e-5 m (the contact
  /// graph's default).
  double contact_tolerance = 0.0;
  /// The body is clear when its box is outside the obstacles' box grown by this; 0: 2 % of the
  /// moving body's size, at least twice the contact tolerance.
  double clearance_margin = 0.0;
  /// Smallest step of a straight line (steps grow to the FCL distance when it is larger, which
  /// is exact for a translation); walls thinner than this may be missed. 0: 0.5 % of the median
  /// body size.
  double step = 0.0;
  bool canonical_axes = true;      ///< +z, +x, -x, +y, -y, -z
  bool contact_directions = true;  ///< away from every start contact normal
  int hemisphere_samples = 64;     ///< Fibonacci directions on the upper hemisphere

  bool rrt = true;                   ///< fall back to the targetless RRT when every line is blocked
  double rrt_time_limit_s = 5.0;     ///< wall-time budget of the RRT (both attempts)
  int64_t rrt_max_samples = 200000;  ///< samples budget of the RRT (both attempts)
  double rrt_range = 0.0;            ///< RRT extension length; 0: 12 % of the body size
  /// Motion-check resolution, length units of point displacement; 0: 0.5 % of the body size.
  double rrt_resolution = 0.0;
  double rrt_goal_bias = 0.05;
  /// First attempt: orientations sampled around the start orientation with this standard
  /// deviation (radians); then uniformly on SO(3) if that attempt fails. 0 skips the first.
  double rrt_orientation_stddev = 0.05;
  double rrt_near_start_share = 0.5;  ///< share of the budgets given to the first attempt
  /// Each tree draws at most this many samples before a restart with a new seed.
  int64_t rrt_restart_samples = 20000;
  bool simplify = true;  ///< shortcut the RRT path (re-validated afterwards)
  uint32_t seed = 1;     ///< the RRT's random numbers; same seed, same result

  /// Nominal speed of the time parametrisation: a point of the body moves at most this fast
  /// (|v| + radius * |omega| <= nominal_speed), m/s.
  double nominal_speed = 0.1;

  /// Checks ranges; violations are named `prefix` + "/field". Errors: kInvalidArgument.
  Result<bool> Validate(const std::string& prefix = "") const;
};

enum class RemovalMethod { kStraight, kRrt };

/// "straight" or "rrt".
const char* RemovalMethodName(RemovalMethod method);

/// A pose of the moving body `t` seconds into its removal.
struct TimedPose {
  double t = 0.0;
  Pose X_WB;
};

/// One straight-line direction that failed, and why.
struct BlockedDirection {
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();
  std::vector<int> blocked_by;  ///< body ids hit first (sorted)
  bool ground = false;          ///< the ground was hit
  bool skipped = false;         ///< not traced: it points into a start contact
  double travel = 0.0;          ///< distance travelled when the collision was found
};

/// The removal of one body.
struct RemovalResult {
  int body = 0;  ///< body id
  bool found = false;
  RemovalMethod method = RemovalMethod::kStraight;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  ///< straight lines: unit direction
  std::vector<TimedPose> path;                          ///< from the start pose to a clear pose
  double length = 0.0;  ///< sum over segments of |dp| + radius * angle, m
  double planning_time_s = 0.0;
  /// Not found: why, and which bodies blocked the lines (union over directions, sorted ids).
  std::string reason;
  std::vector<int> blocked_by;
  bool blocked_by_ground = false;
  int directions_tried = 0;
  std::vector<BlockedDirection> blocked_directions;  ///< in the order they were tried
  int64_t rrt_samples = 0;  ///< samples the RRT drew (0 when it did not run)
  int rrt_attempts = 0;
};

/// A removal sequence.
struct MotionPlan {
  std::vector<RemovalResult> steps;  ///< up to and including the first step that failed
  bool complete = false;             ///< every body of the sequence was removed
  double planning_time_s = 0.0;
};

/// Straight-line outcome of one direction.
struct LineCheck {
  bool free = false;
  double length = 0.0;  ///< travel to the clear pose when free
  BlockedDirection blocked;
};

/// Traces the moving body of `world` along unit `direction` until its box is clear, with the
/// contact policy above. `abort` (optional) is polled between steps; an aborted check is not
/// free and has travel -1. Resolved options only: call ResolveOptions first.
LineCheck CheckStraightLine(const CollisionWorld& world, const Eigen::Vector3d& direction,
                            const RemovalOptions& resolved,
                            const std::function<bool()>& abort = {});

/// Fills the automatic (zero) lengths of `options` for `world`.
RemovalOptions ResolveOptions(const CollisionWorld& world, const RemovalOptions& options);

/// Candidate directions in the order they are tried: canonical axes, contact directions, then
/// hemisphere samples not pointing into a start contact (`skipped` lists those that do).
std::vector<Eigen::Vector3d> CandidateDirections(const CollisionWorld& world,
                                                 const RemovalOptions& resolved,
                                                 std::vector<BlockedDirection>* skipped);

/// Removes the moving body of `world`: straight lines (traced in parallel on `runner`), then
/// the RRT. Errors: kInvalidArgument for bad options, kCancelled, kInternal (FCL or OMPL threw).
Result<RemovalResult> PlanRemoval(const CollisionWorld& world, const RemovalOptions& options,
                                  TaskRunner& runner, const CancelToken& cancel = {});

/// Removes the bodies `body_ids` in this order, each against the bodies that remain (bodies not
/// in the list stay; fixed bodies and the ground always stay). Stops after the first body that
/// cannot be removed. Errors: kInvalidArgument ("/sequence/i") for an unknown, fixed or repeated
/// id; those of PlanRemoval.
Result<MotionPlan> PlanRemovalSequence(const Scene& scene,
                                       std::shared_ptr<const MotionGeometry> geometry,
                                       const std::vector<int>& body_ids,
                                       const RemovalOptions& options, TaskRunner& runner,
                                       const CancelToken& cancel = {});

}  // namespace dismantle
