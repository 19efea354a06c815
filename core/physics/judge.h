#pragma once
// The verdict of Algorithm 2 with the pose criterion of SPEC.md, applied at every check of a
// simulation: during the settle, drift, rotation and vertical motion are bounded and a body
// whose rotation is driven (not decaying under the damper) ends the settle early; after it,
// speeds too, and at the end every body must be at rest. Pure; no Simbody.

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/physics/body_model.h"
#include "core/physics/stability.h"

namespace dismantle {

/// How a body moves at a check, in ground.
struct BodyMotion {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d com = Eigen::Vector3d::Zero();    ///< mass centre
  Eigen::Vector3d v_com = Eigen::Vector3d::Zero();  ///< mass-centre velocity
  Eigen::Vector3d w = Eigen::Vector3d::Zero();
};

/// The body that broke a bound the most (as a multiple of it) and which bound, in words.
struct Violation {
  size_t body = 0;  ///< index into the check's bodies
  std::string reason;
};

/// The phase of a check.
enum class CheckPhase {
  kSettle,  ///< damped: drift, rotation and vertical motion bounded; drive test
  kRun,     ///< undamped: speeds bounded as well
  kEnd,     ///< the last check: every body at rest
};

class Judge {
 public:
  Judge(const std::vector<BodyModel>& bodies, const StabilityOptions& options);

  /// Judges one check (motions indexed like the bodies; fixed bodies ignored).
  std::optional<Violation> Check(CheckPhase phase, const std::vector<BodyMotion>& motions);

  /// After a settle check: a body's angular velocity has stayed at or above the drive
  /// threshold for three checks without decaying by more than kHeld per check.
  bool driven() const { return driven_; }

  /// The settle ended: vertical motion is measured from these mass-centre heights from now on.
  void StartRun(const std::vector<double>& com_z) { z_run_ = com_z; }

  double max_linear_speed() const { return max_linear_speed_; }
  double max_angular_speed() const { return max_angular_speed_; }

  /// A check's angular speed that is at least this fraction of the one before counts as held.
  static constexpr double kHeld = 0.95;

 private:
  const std::vector<BodyModel>& bodies_;
  StabilityOptions options_;
  double rotation_tolerance_rad_;
  double drive_w_;                              // rad/s, infinite when the drive test is off
  std::vector<double> z_run_;                   // per body
  std::vector<std::array<double, 3>> history_;  // |w| at the last three settle checks, newest first
  bool driven_ = false;
  double max_linear_speed_ = 0.0;
  double max_angular_speed_ = 0.0;
};

/// Short number formatting for verdict reasons ("5.2", "0.517").
std::string ShortNumber(double x);

}  // namespace dismantle
