#include "core/physics/judge.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <utility>

#include <Eigen/Geometry>

namespace dismantle {

using Eigen::Matrix3d;
using Eigen::Vector3d;

namespace {

constexpr double kPi = 3.14159265358979323846;

double RotationAngle(const Eigen::Quaterniond& q0, const Matrix3d& R) {
  const Matrix3d D = q0.toRotationMatrix().transpose() * R;
  const double c = std::clamp((D.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c);
}

}  // namespace

std::string ShortNumber(double x) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.3g", x);
  return buffer;
}

Judge::Judge(const std::vector<BodyModel>& bodies, const StabilityOptions& options)
    : bodies_(bodies),
      options_(options),
      rotation_tolerance_rad_(options.rotation_tolerance_deg * kPi / 180.0),
      drive_w_(options.settle_drive_accel > 0.0 && options.settle_angular_damping > 0.0
                   ? options.settle_drive_accel / options.settle_angular_damping
                   : std::numeric_limits<double>::infinity()),
      z_run_(bodies.size()),
      history_(bodies.size(), {0.0, 0.0, 0.0}) {
  for (size_t k = 0; k < bodies.size(); ++k)
    z_run_[k] = (bodies[k].X_WB0 * bodies[k].p_BoBcm).z();
}

std::optional<Violation> Judge::Check(CheckPhase phase, const std::vector<BodyMotion>& motions) {
  const StabilityOptions& o = options_;
  double worst = 0.0;
  std::optional<Violation> found;
  // Keeps the largest ratio above 1 (the first body wins a tie). Its reason is written only
  // then: most checks of most steps find nothing, and formatting took ~3 % of a check.
  auto note = [&](size_t k, double ratio, const char* what, double value, const char* unit) {
    if (ratio > 1.0 && ratio > worst) {
      worst = ratio;
      found = Violation{k, what + ShortNumber(value) + unit};
    }
  };
  driven_ = false;
  for (size_t k = 0; k < bodies_.size(); ++k) {
    const BodyModel& b = bodies_[k];
    if (b.fixed) continue;
    const BodyMotion& m = motions[k];
    const double v = m.v_com.norm(), w = m.w.norm();
    const double scale = b.tolerance_scale;
    max_linear_speed_ = std::max(max_linear_speed_, v);
    max_angular_speed_ = std::max(max_angular_speed_, w);
    const Vector3d com0 = b.X_WB0 * b.p_BoBcm;
    const double drift = (m.com - com0).head<2>().norm();
    const double angle = RotationAngle(b.X_WB0.q, m.R);
    note(k, drift / (o.drift_tolerance * scale), "drifted ", drift * 1e3, " mm horizontally");
    note(k, angle / rotation_tolerance_rad_, "rotated ", angle * 180.0 / kPi, " deg");
    if (phase == CheckPhase::kSettle) {
      // The damper stops a free rotation within 1 / settle_angular_damping s, and contact
      // rocking decays from check to check; an angular velocity that holds for three checks
      // is driven by an unbalanced torque (a body tipping), so the settle can end now.
      std::array<double, 3>& h = history_[k];
      h = {w, h[0], h[1]};
      driven_ = driven_ || (h[2] >= drive_w_ && h[1] >= kHeld * h[2] && h[0] >= kHeld * h[1]);
      const double dz = std::abs(m.com.z() - com0.z());
      note(k, dz / (o.settle_vertical_tolerance * scale), "moved ", dz * 1e3,
           " mm vertically while settling");
      continue;
    }
    const double dz = std::abs(m.com.z() - z_run_[k]);
    note(k, dz / (o.vertical_tolerance * scale), "moved ", dz * 1e3, " mm vertically");
    note(k, v / (o.lin_vel_threshold * scale), "linear speed ", v, " m/s");
    note(k, w / o.ang_vel_threshold, "angular speed ", w, " rad/s");
    if (phase == CheckPhase::kEnd) {
      note(k, v / (o.rest_lin_vel * scale), "not at rest: ", v, " m/s");
      note(k, w / o.rest_ang_vel, "not at rest: ", w, " rad/s");
    }
  }
  return found;
}

}  // namespace dismantle
