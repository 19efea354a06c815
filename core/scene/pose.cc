#include "core/scene/pose.h"

namespace dismantle {

Eigen::Quaterniond QuaternionFromRpy(double roll, double pitch, double yaw) {
  // Extrinsic x-y-z (fixed axes): R = Rz(yaw) * Ry(pitch) * Rx(roll).
  const Eigen::Quaterniond q = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX());
  return q.normalized();
}

}  // namespace dismantle
