#include <cmath>
#include <string>
#include <vector>

#include "core/physics/stability.h"

namespace dismantle {

Result<bool> StabilityOptions::Validate(const std::string& prefix) const {
  std::vector<FieldViolation> v;
  auto check = [&](bool ok, const char* field, const char* detail) {
    if (!ok) v.push_back({prefix + "/" + field, detail});
  };
  auto finite = [](double x) {
    return std::isfinite(x);
  };
  check(finite(simulated_time) && simulated_time > 0 && simulated_time <= 60, "simulated_time",
        "must be in (0, 60] s");
  check(finite(settle_time) && settle_time >= 0 && settle_time < simulated_time, "settle_time",
        "must be in [0, simulated_time)");
  check(finite(settle_damping) && settle_damping >= 0 && settle_damping <= 1e3, "settle_damping",
        "must be in [0, 1000] 1/s");
  check(finite(settle_angular_damping) && settle_angular_damping >= 0 &&
            settle_angular_damping <= 1e5,
        "settle_angular_damping", "must be in [0, 1e5] 1/s");
  check(finite(check_interval) && check_interval >= 1e-4 && check_interval <= 0.1, "check_interval",
        "must be in [1e-4, 0.1] s");
  check(finite(settle_hunt_crossley) && settle_hunt_crossley >= 0 && settle_hunt_crossley <= 1e4,
        "settle_hunt_crossley", "must be in [0, 1e4] s/m");
  check(finite(settle_drive_accel) && settle_drive_accel >= 0 && settle_drive_accel <= 1e4,
        "settle_drive_accel", "must be in [0, 1e4] rad/s^2");
  check(finite(lin_vel_threshold) && lin_vel_threshold > 0, "lin_vel_threshold",
        "must be positive");
  check(finite(ang_vel_threshold) && ang_vel_threshold > 0, "ang_vel_threshold",
        "must be positive");
  check(finite(rest_lin_vel) && rest_lin_vel > 0, "rest_lin_vel", "must be positive");
  check(finite(rest_ang_vel) && rest_ang_vel > 0, "rest_ang_vel", "must be positive");
  check(finite(drift_tolerance) && drift_tolerance > 0, "drift_tolerance", "must be positive");
  check(finite(vertical_tolerance) && vertical_tolerance > 0, "vertical_tolerance",
        "must be positive");
  check(finite(settle_vertical_tolerance) && settle_vertical_tolerance > 0,
        "settle_vertical_tolerance", "must be positive");
  check(finite(rotation_tolerance_deg) && rotation_tolerance_deg > 0 && rotation_tolerance_deg < 90,
        "rotation_tolerance_deg", "must be in (0, 90)");
  check(finite(contact_sink) && contact_sink >= 1e-7 && contact_sink <= 1e-2, "contact_sink",
        "must be in [1e-7, 1e-2] m");
  check(finite(min_stiffness) && min_stiffness >= 1e2 && min_stiffness <= 1e12, "min_stiffness",
        "must be in [1e2, 1e12] N/m");
  check(finite(hunt_crossley) && hunt_crossley >= 0 && hunt_crossley <= 1e4, "hunt_crossley",
        "must be in [0, 1e4] s/m");
  check(finite(transition_velocity) && transition_velocity >= 1e-7 && transition_velocity <= 1,
        "transition_velocity", "must be in [1e-7, 1] m/s");
  check(
      finite(penetration_tolerance) && penetration_tolerance >= 0 && penetration_tolerance <= 0.01,
      "penetration_tolerance", "must be in [0, 0.01] m");
  check(finite(initial_preload) && initial_preload >= 0 && initial_preload <= 10, "initial_preload",
        "must be in [0, 10] contact sinks");
  check(cylinder_sides >= 6 && cylinder_sides <= 128, "cylinder_sides", "must be in [6, 128]");
  check(finite(accuracy) && accuracy >= 1e-8 && accuracy <= 1e-1, "accuracy",
        "must be in [1e-8, 0.1]");
  check(finite(max_wall_time_s) && max_wall_time_s > 0 && max_wall_time_s <= 3600,
        "max_wall_time_s", "must be in (0, 3600] s");
  check(bdf_max_order >= 1 && bdf_max_order <= 5, "bdf_max_order", "must be in [1, 5]");
  check(max_steps > 0, "max_steps", "must be positive");
  check(band_newton == 0 || band_newton == 1, "band_newton", "must be 0 or 1");
  check(equilibrium_preload == 0 || equilibrium_preload == 1, "equilibrium_preload",
        "must be 0 or 1");
  check(statics_certificate == 0 || statics_certificate == 1, "statics_certificate",
        "must be 0 or 1");
  check(max_fallbacks >= 0 && max_fallbacks <= 8, "max_fallbacks", "must be in [0, 8]");
  if (!v.empty()) return Fail(ErrorCode::kInvalidArgument, "invalid stability options", v);
  return true;
}

}  // namespace dismantle
