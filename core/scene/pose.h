#pragma once
// Rigid transforms in monogram notation: X_WB is frame B's pose measured in world frame W.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace dismantle {

/// A rigid pose: rotation R_WB (unit quaternion) and position p_WBo.
struct Pose {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();

  /// Maps a point measured in B to W.
  Eigen::Vector3d operator*(const Eigen::Vector3d& p_BQ) const { return q * p_BQ + p; }
  /// Composition X_WC = X_WB * X_BC.
  Pose operator*(const Pose& X_BC) const { return Pose{q * X_BC.p + p, q * X_BC.q}; }
  /// The inverse transform X_BW.
  Pose Inverse() const {
    const Eigen::Quaterniond qi = q.conjugate();
    return Pose{-(qi * p), qi};
  }
};

/// Rotation from roll, pitch, yaw (radians) about fixed x, y, z axes: R = Rz(yaw) Ry(pitch)
/// Rx(roll).
Eigen::Quaterniond QuaternionFromRpy(double roll, double pitch, double yaw);

}  // namespace dismantle
