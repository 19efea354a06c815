#pragma once
// The bodies of one stability check: what each body is (its model, fixed for the whole check)
// and where it is (its pose, the scratch state that every force evaluation refreshes). Pure
// Eigen; shared by the contact force, the Newton matrix model and the verdict.

#include <cstdint>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/geometry/body_geometry.h"
#include "core/geometry/polytope_contact.h"
#include "core/physics/stability.h"
#include "core/scene/scene.h"

namespace dismantle {

/// Tolerances marked "scaled" in StabilityOptions are given for bodies of this size, m.
constexpr double kSizeScaleLength = 0.1;

/// One body taking part in a check: free (simulated) or fixed (part of the ground).
struct BodyModel {
  int scene_index = 0;
  bool fixed = false;
  const BodyGeometry* geometry = nullptr;
  std::vector<std::vector<PolytopeEdge>> edges;  ///< per piece
  double friction = 0.6;
  double stiffness = 1e5;  ///< contact stiffness per unit contact weight, N/m
  double mass = 0.0;
  Eigen::Vector3d p_BoBcm = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inertia_o = Eigen::Matrix3d::Identity();  ///< about the body origin, body frame
  double tolerance_scale = 1.0;                             ///< max(1, size / kSizeScaleLength)
  Pose X_WB0;                                               ///< the given pose
};

/// Where a body is and how it moves (ground frame), with its geometry posed there.
struct BodyPose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();  ///< body origin
  Eigen::Vector3d w = Eigen::Vector3d::Zero();  ///< angular velocity
  Eigen::Vector3d v = Eigen::Vector3d::Zero();  ///< origin velocity
  std::vector<WorldPolytope> world;             ///< per piece
  std::vector<Eigen::Vector3d> sphere_centers;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< bounding-sphere centre
};

/// The bodies of configuration `mask` of the scene (fixed bodies always), in scene order. The
/// contact stiffness of each comes from EstimateLoads, so every configuration of a scene uses
/// the same.
std::vector<BodyModel> MakeBodyModels(const Scene& scene, const SceneGeometry& geometry,
                                      uint64_t mask, const StabilityOptions& options);

/// Each body at its given pose, at rest.
std::vector<BodyPose> GivenPoses(const std::vector<BodyModel>& bodies);

/// Poses the body's geometry at pose->R, pose->p.
void PoseGeometry(const BodyModel& body, BodyPose* pose);

/// Moves the body to (R, p), re-posing its geometry only if it moved.
void MoveBody(const BodyModel& body, const Eigen::Matrix3d& R, const Eigen::Vector3d& p,
              BodyPose* pose);

/// World bounding box (lo, hi) of the posed geometry.
std::pair<Eigen::Vector3d, Eigen::Vector3d> WorldBox(const BodyModel& body, const BodyPose& pose);

/// Median body size of the scene, the length that normalises contact weights and slops.
double ReferenceLength(const SceneGeometry& geometry);

/// The load each body's contacts carry, estimated once per scene: the weight of all free bodies
/// connected to it through overlapping bounding spheres (0 for fixed bodies), N.
std::vector<double> EstimateLoads(const Scene& scene, const SceneGeometry& geometry);

}  // namespace dismantle
