#pragma once
// The stability check of Algorithm 2: simulate a configuration from rest under gravity and
// contact, and decide whether it stays where it is. Implemented on Simbody in its own C++17
// library; this header exposes only the project's types.

#include <cstdint>
#include <string>
#include <vector>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/common/verdict.h"
#include "core/geometry/body_geometry.h"
#include "core/scene/scene.h"

namespace dismantle {

/// Parameters of the stability test. Lengths marked "scaled" are multiplied by
/// max(1, body size / 0.1 m) for each body, so the same defaults hold from 10 cm parts to metre
/// blocks.
struct StabilityOptions {
  // Protocol.
  double simulated_time = 1.5;  ///< T: total simulated time, s (settle included)
  double settle_time = 0.3;     ///< damped settle at the start, s (0 disables it)
  double settle_damping = 2.0;  ///< linear damping rate during the settle, 1/s (x mass)
  double settle_angular_damping =
      1000.0;                    ///< angular damping rate during the settle, 1/s (x inertia)
  double check_interval = 0.01;  ///< simulated time between checks, s
  /// Hunt-Crossley dissipation during the settle, s/m. The settle only absorbs the contacts'
  /// engagement; about 200 s/m damps a contact at its static sink critically, and more makes
  /// the stiff start cheap for the integrator. Statics, hence verdicts, do not depend on it.
  double settle_hunt_crossley = 500.0;
  /// Ends the settle early when a body is driven to rotate: its angular velocity under the
  /// damper stays at or above settle_drive_accel / settle_angular_damping (an undamped angular
  /// acceleration, rad/s^2) without decaying for three checks. The undamped phase then gives
  /// the verdict at once instead of after settle_time. 0 disables it.
  double settle_drive_accel = 5.0;
  // Verdict thresholds (Algorithm 2 plus the pose criterion of SPEC.md).
  double lin_vel_threshold = 0.05;          ///< m/s after the settle (scaled)
  double ang_vel_threshold = 0.5;           ///< rad/s after the settle
  double rest_lin_vel = 0.01;               ///< m/s: must be below at the end (scaled)
  double rest_ang_vel = 0.05;               ///< rad/s: must be below at the end
  double drift_tolerance = 0.005;           ///< horizontal drift from the given pose, m (scaled)
  double vertical_tolerance = 0.005;        ///< vertical motion after the settle, m (scaled)
  double settle_vertical_tolerance = 0.02;  ///< vertical motion during the settle, m (scaled)
  double rotation_tolerance_deg = 3.0;      ///< rotation from the given pose
  // Contact model.
  double contact_sink = 1e-5;          ///< static sink of the whole load on one 4-corner face, m
  double min_stiffness = 1e5;          ///< floor of the per-corner stiffness, N/m
  double hunt_crossley = 100.0;        ///< dissipation c, s/m
  double transition_velocity = 1e-4;   ///< friction regularisation, m/s
  double penetration_tolerance = 0.0;  ///< initial overlap ignored by the contact force, m
  /// Initial pre-load: each body starts this many contact sinks deeper per stack level, so the
  /// contacts are engaged from the first step (0 disables it).
  double initial_preload = 1.0;
  /// 1: the pre-load is instead the sinks at which the vertical contacts carry every body
  /// (EquilibriumSinks, with the per-level sinks above as the probe), so the check starts near
  /// its static equilibrium instead of 2-50 times too deep in a tall stack; 0: per level.
  int equilibrium_preload = 1;
  int cylinder_sides = 16;
  // Integrator and watchdog.
  double accuracy = 1e-3;  ///< CPodes relative accuracy
  /// Highest BDF order CPodes may use (1-5). Order 2 needs fewer Jacobians than 5 here: contact
  /// points appear and vanish, and higher orders fail more Newton iterations at each change.
  int bdf_max_order = 2;
  /// 1: CPodes factors the Newton matrix as a band of the state ordered body by body along the
  /// contacts when that is cheaper than dense (large packed structures: 54 blocks, 702 x 702);
  /// 0: always dense. The verdicts do not depend on it, only the cost of a check.
  int band_newton = 1;
  /// Wall-time budget of a check, fallbacks included; a check that cannot decide within it is
  /// reported as undecided.
  double max_wall_time_s = 60.0;
  int64_t max_steps = 2000000;  ///< step budget of one integration attempt
  /// Integration attempts after the first when one fails (solver failure, budget): each uses
  /// the next fallback of StabilityFallbacks(). 0 disables them.
  int max_fallbacks = 2;
  /// 1: before simulating an island, the static-equilibrium certificate (statics.h) looks for
  /// contact forces that balance it at the given poses; when none exist the configuration is
  /// unstable without simulation. Feasible islands are simulated as before. 0: always simulate.
  int statics_certificate = 1;

  /// Checks every field; errors name the field as "/<prefix>/<field>" pointers.
  Result<bool> Validate(const std::string& prefix = "") const;
};

/// The verdict of one check.
struct StabilityReport {
  Verdict verdict = Verdict::kUnstable;
  bool stable = false;   ///< verdict == kStable
  int first_mover = -1;  ///< body id that violated a bound first, -1 if none
  /// Which bound, in words (unstable), or why the check could not decide (undecided); empty if
  /// stable.
  std::string reason;
  /// Integration attempts per island summed (1 when the first attempt decided each island).
  int attempts = 0;
  /// The fallbacks that decided islands, by name ("bdf_max_order=5"), joined by ", ".
  std::string fallback;
  double max_linear_speed = 0.0;   ///< over every checked step (settle included), m/s
  double max_angular_speed = 0.0;  ///< rad/s
  double simulated_time = 0.0;     ///< s, less than T on early exit
  double wall_time = 0.0;          ///< s
  int64_t steps = 0;               ///< integrator steps taken
  int64_t realizations = 0;        ///< force evaluations (the machine-independent cost)
  int64_t jacobians = 0;           ///< Newton matrices built
  /// The part of `realizations` spent building Newton matrices by differencing Simbody (only
  /// when the contact model cannot, see JacobianAudit).
  int64_t jacobian_realizations = 0;
  int64_t factorizations = 0;  ///< LU factorizations of the Newton matrix
  /// The Newton matrix of some attempt was factored as a band (see band_newton).
  bool band_newton = false;
  /// The static-equilibrium certificate proved the configuration unstable (no simulation).
  bool decided_by_statics = false;
  double statics_seconds = 0.0;  ///< wall time of the certificate's programs, s (in wall_time)
  int statics_programs = 0;      ///< programs solved (one per island checked)
  int statics_rows = 0;          ///< rows of the largest program
  int statics_columns = 0;       ///< columns of the largest program
};

/// One way of integrating again when an attempt fails: a name for reports and the change to the
/// options. Listed in the order they are tried.
struct StabilityFallback {
  const char* name;
  void (*apply)(StabilityOptions* options);
};
/// The fallbacks, in order: the integrator only (higher BDF order: fewer Newton failures where
/// contacts switch), then the friction regularisation relaxed tenfold (its creep stays within
/// the drift tolerance up to about 95 % friction use over T).
const std::vector<StabilityFallback>& StabilityFallbacks();

/// Checks whether configuration `mask` (bit i = body index i present; fixed bodies are always
/// present, and their bits are ignored) is stable. Owns its own Simbody system, so concurrent
/// calls from several threads are safe. Deterministic for equal inputs.
/// Errors: kInvalidArgument for bad options, kCancelled when `cancel` fires, kInternal when the
/// simulator fails.
Result<StabilityReport> CheckStability(const Scene& scene, const SceneGeometry& geometry,
                                       uint64_t mask, const StabilityOptions& options,
                                       const CancelToken& cancel = CancelToken());

/// What CheckStabilityAudited found about the Newton matrices. The check builds them by
/// differencing its own model of the free bodies' equations of motion (contacts, gravity, the
/// settle damper, Newton-Euler); the audit differences the Simbody system as well, with the same
/// increments, and compares.
struct JacobianAudit {
  int64_t compared = 0;   ///< Newton matrices built both ways
  int64_t fallbacks = 0;  ///< built by differencing Simbody only: the model disagreed with it
  /// Largest column difference over (that column's largest entry + 1e-4 x the matrix's largest
  /// entry): columns far below the matrix's scale are compared at that scale.
  double max_error = 0.0;
  int64_t realizations = 0;  ///< Simbody evaluations spent on the comparison (not reported)
};

/// CheckStability with the audit above (for tests and benchmarks; slower). The verdict and
/// report are those of CheckStability.
Result<StabilityReport> CheckStabilityAudited(const Scene& scene, const SceneGeometry& geometry,
                                              uint64_t mask, const StabilityOptions& options,
                                              JacobianAudit* audit);

}  // namespace dismantle
