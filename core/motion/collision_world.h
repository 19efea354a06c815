#pragma once
// The collision world of one removal: a moving body against the bodies that remain, the fixed
// bodies and the ground plane, with FCL behind an opaque handle (no FCL type in this header).
// One FCL object per remaining body's shape, each registered separately in a dynamic AABB tree.

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "core/common/error.h"
#include "core/scene/scene.h"

namespace dismantle {

/// The FCL shapes of every body of a scene in body frames, built once and shared read-only by
/// every collision world of that scene (meshes become OBBRSS bounding-volume trees).
class MotionGeometry;

/// Builds the FCL shapes of a validated scene. Errors: kInvalidArgument naming the body's shape
/// when a mesh is unresolved; kInternal if FCL throws.
Result<std::shared_ptr<const MotionGeometry>> BuildMotionGeometry(const Scene& scene);

/// An axis-aligned box in the world frame.
struct WorldBox {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300);
  Eigen::Vector3d hi = Eigen::Vector3d::Constant(-1e300);
  bool empty() const { return (lo.array() > hi.array()).any(); }
};

/// What a pose of the moving body collides with: body ids (sorted) and the ground.
struct CollisionHits {
  std::vector<int> body_ids;
  bool ground = false;
  bool any() const { return ground || !body_ids.empty(); }
};

/// A body the moving body touches (or overlaps) in its start pose.
struct StartContact {
  int body_id = 0;  ///< -1 for the ground
  /// Contact normals pointing from the moving body into the other one, world frame (unit).
  std::vector<Eigen::Vector3d> n_W;
  double distance = 0.0;  ///< >= 0 apart, 0 when touching or overlapping
};

/// A moving body and its obstacles. Copies share the same immutable state; every query is const
/// and safe to call from several threads at once.
class CollisionWorld {
 public:
  /// The world in which body `mover` (an index into scene.bodies) leaves from its scene pose, and
  /// the bodies of `obstacles` (a mask of body indices; fixed bodies are always added, `mover`
  /// never) plus the ground stay. Errors: kInvalidArgument for a bad index.
  static Result<CollisionWorld> Create(const Scene& scene,
                                       std::shared_ptr<const MotionGeometry> geometry, int mover,
                                       uint64_t obstacles);

  /// True if the moving body at X_WB collides with (or touches) an obstacle or the ground. When
  /// `hits` is given, every colliding obstacle is listed; otherwise the query stops at the first.
  bool Collides(const Pose& X_WB, CollisionHits* hits = nullptr) const;
  /// A lower bound on the distance from the moving body at X_WB to every obstacle and the ground
  /// (<= 0 when colliding). Moving every point of the body by less than this is collision-free.
  /// With `abs_err` > 0 FCL may prune by that much (and by 50 %): faster, and still a bound.
  double Distance(const Pose& X_WB, double abs_err = 0.0) const;
  /// True if the moving body at X_WB is at least `clearance` away from every obstacle and the
  /// ground (cheaper than Distance: the search stops at the clearance).
  bool HasClearance(const Pose& X_WB, double clearance) const;
  /// Obstacles (and the ground) within `tolerance` of the moving body in its start pose.
  std::vector<StartContact> StartContacts(double tolerance) const;

  /// The world box of the moving body at X_WB (exact for translations of the start box).
  WorldBox MoverBox(const Pose& X_WB) const;
  /// True if the moving body's box at X_WB lies outside the obstacles' box grown by `margin`.
  bool IsClear(const Pose& X_WB, double margin) const;

  const Pose& X_WB_start() const;
  /// The box of every obstacle except the ground (empty when only the ground remains).
  const WorldBox& obstacles_box() const;
  /// Radius of the moving body about its body origin: no point moves more than
  /// |dp| + radius * angle under a motion of the pose.
  double mover_radius() const;
  /// Largest extent of the moving body's box.
  double mover_size() const;
  /// Median of the largest extents of all bodies of the scene (the tolerance scale).
  double median_body_size() const;
  int mover_id() const;
  bool ground_enabled() const;
  double ground_height() const;

 private:
  struct Impl;
  explicit CollisionWorld(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}
  std::shared_ptr<const Impl> impl_;
};

}  // namespace dismantle
