// One attempt of a check on Simbody. Compiled as C++17 and without NDEBUG, like every Simbody
// file (see CMakeLists.txt).
#include "core/physics/simulate.h"

#include <Simbody.h>

#include <chrono>
#include <cmath>
#include <deque>
#include <exception>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/physics/body_model.h"
#include "core/physics/contact_model.h"
#include "core/physics/cpodes_driver.h"
#include "core/physics/islands.h"
#include "core/physics/jacobian_model.h"
#include "core/physics/judge.h"
#include "core/physics/preload.h"
#include "core/physics/simbody_forces.h"
#include "core/physics/watchdog.h"

namespace dismantle {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

// An attempt whose Newton iteration keeps failing has stalled: over the last this many steps
// (at least), more Newton matrices than this share of them (a healthy check builds one every 3 to
// 10 steps; a stalled one, on an 18-level Jenga tower with one block pulled, 2,000 in 2,400 steps
// until the wall-time budget). It is undecided, and the next fallback integrates it again.
constexpr int64_t kStallMinSteps = 300;
constexpr double kStallJacobianShare = 0.6;
// Slack on simulated times compared with check times (rounding of step * interval), s.
constexpr double kTimeSlack = 1e-9;

// The Simbody system of one attempt: a Free mobilizer per free body, gravity, the contact force
// and the settle damper. The forces refer to `bodies` and `mobods`, which outlive the system.
struct SimbodyScene {
  SimTK::MultibodySystem system;
  SimTK::SimbodyMatterSubsystem matter{system};
  SimTK::GeneralForceSubsystem forces{system};
  std::unique_ptr<SimTK::Force::UniformGravity> gravity;
  std::unique_ptr<SimTK::Force::Custom> contact;
  std::unique_ptr<SimTK::Force::Custom> damper;
  ContactForce* contact_force = nullptr;  // owned by `contact`

  SimbodyScene(const Scene& scene, const std::vector<BodyModel>& bodies, Mobods* mobods,
               const ContactParams& params, const StabilityOptions& options,
               const Watchdog* watchdog) {
    gravity =
        std::make_unique<SimTK::Force::UniformGravity>(forces, matter, ToSimTK(scene.gravity));
    mobods->assign(bodies.size(), SimTK::MobilizedBodyIndex());
    for (size_t k = 0; k < bodies.size(); ++k) {
      if (bodies[k].fixed) continue;
      const MassProperties& mp = scene.bodies[bodies[k].scene_index].mass_properties;
      const Matrix3d& I = mp.I_Bcm;
      const SimTK::Inertia I_cm(I(0, 0), I(1, 1), I(2, 2), I(0, 1), I(0, 2), I(1, 2));
      const SimTK::Vec3 com = ToSimTK(mp.p_BoBcm);
      const SimTK::Inertia I_o = I_cm.shiftFromMassCenter(-com, mp.mass);
      SimTK::Body::Rigid rigid(SimTK::MassProperties(mp.mass, com, I_o));
      SimTK::MobilizedBody::Free mobod(matter.Ground(), SimTK::Transform(), rigid,
                                       SimTK::Transform());
      (*mobods)[k] = mobod.getMobilizedBodyIndex();
    }
    contact_force = new ContactForce(matter, bodies, *mobods, params, watchdog);
    contact = std::make_unique<SimTK::Force::Custom>(forces, contact_force);
    // The settle only has to absorb the contacts' engagement: more dissipation there spares
    // the integrator most of the stiff start (the verdict thresholds apply after it).
    if (options.settle_time > 0.0) contact_force->SetHuntCrossley(options.settle_hunt_crossley);
    damper = std::make_unique<SimTK::Force::Custom>(
        forces, new SettleDamper(matter, bodies, *mobods, options.settle_damping,
                                 options.settle_angular_damping));
  }
};

// The initial state: every free body at its given pose, lowered by its pre-load sink, at rest.
SimTK::State InitialState(SimbodyScene& sim, const std::vector<BodyModel>& bodies,
                          const Mobods& mobods, const std::vector<double>& sinks, bool settling) {
  SimTK::State state = sim.system.realizeTopology();
  if (!settling) sim.damper->disable(state);
  for (size_t k = 0; k < bodies.size(); ++k) {
    if (bodies[k].fixed) continue;
    const Eigen::Quaterniond& q = bodies[k].X_WB0.q;
    const SimTK::Rotation R(SimTK::Quaternion(q.w(), q.x(), q.y(), q.z()));
    const Vector3d p0 = bodies[k].X_WB0.p - Vector3d(0, 0, sinks[k]);
    sim.matter.getMobilizedBody(mobods[k]).setQToFitTransform(state,
                                                              SimTK::Transform(R, ToSimTK(p0)));
  }
  sim.system.realize(state, SimTK::Stage::Velocity);
  return state;
}

// How every body moves in a reported state.
std::vector<BodyMotion> Motions(const SimbodyScene& sim, const std::vector<BodyModel>& bodies,
                                const Mobods& mobods, const SimTK::State& s) {
  std::vector<BodyMotion> motions(bodies.size());
  for (size_t k = 0; k < bodies.size(); ++k) {
    if (bodies[k].fixed) continue;
    const SimTK::MobilizedBody& mb = sim.matter.getMobilizedBody(mobods[k]);
    BodyMotion& m = motions[k];
    m.R = ToEigen(mb.getBodyRotation(s));
    const Vector3d p = ToEigen(mb.getBodyOriginLocation(s));
    m.w = ToEigen(mb.getBodyAngularVelocity(s));
    m.com = m.R * bodies[k].p_BoBcm + p;
    m.v_com = ToEigen(mb.getBodyOriginVelocity(s)) + m.w.cross(m.com - p);
  }
  return motions;
}

// The mass-centre heights in a state (realized to Position).
std::vector<double> MassCentreHeights(const SimbodyScene& sim, const std::vector<BodyModel>& bodies,
                                      const Mobods& mobods, const SimTK::State& s) {
  std::vector<double> z(bodies.size(), 0.0);
  for (size_t k = 0; k < bodies.size(); ++k) {
    if (bodies[k].fixed) continue;
    const SimTK::MobilizedBody& mb = sim.matter.getMobilizedBody(mobods[k]);
    z[k] = ToEigen(mb.findStationLocationInGround(s, ToSimTK(bodies[k].p_BoBcm))).z();
  }
  return z;
}

}  // namespace

Result<StabilityReport> SimulateOnce(const Scene& scene, const SceneGeometry& geometry,
                                     uint64_t mask, const StabilityOptions& options,
                                     const CancelToken& cancel, JacobianAudit* audit) {
  const auto wall_start = std::chrono::steady_clock::now();
  auto wall_seconds = [&wall_start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  };
  StabilityReport report;
  report.attempts = 1;
  const std::vector<BodyModel> bodies = MakeBodyModels(scene, geometry, mask, options);
  const std::vector<BodyPose> given = GivenPoses(bodies);
  bool any_free = false;
  for (const BodyModel& b : bodies)
    any_free = any_free || !b.fixed;
  if (!any_free) {
    report.verdict = Verdict::kStable;
    report.stable = true;
    report.wall_time = wall_seconds();
    return report;
  }

  const Watchdog watchdog(cancel, options.max_wall_time_s);
  const ContactParams params = MakeContactParams(scene, options, ReferenceLength(geometry));
  std::optional<Violation> violation;
  Judge judge(bodies, options);
  bool stalled = false;
  try {
    // Set up.
    Mobods mobods;
    SimbodyScene sim(scene, bodies, &mobods, params, options, &watchdog);
    const bool settling = options.settle_time > 0.0;
    std::vector<double> sinks =
        PreloadSinks(bodies, given, options.initial_preload * options.contact_sink);
    if (options.equilibrium_preload != 0) {
      sinks = EquilibriumSinks(bodies, given, params, scene.gravity, sinks);
    }
    SimTK::State state = InitialState(sim, bodies, mobods, sinks, settling);
    IntegratorSettings settings;
    settings.accuracy = options.accuracy;
    settings.max_order = options.bdf_max_order;
    settings.max_steps = options.max_steps;
    settings.touch_margin = params.edge_slop;
    settings.transition_velocity = options.transition_velocity;
    settings.band = options.band_newton != 0;
    settings.jacobian = audit != nullptr ? NewtonJacobian::kAudited : NewtonJacobian::kModel;
    settings.stall_steps = kStallMinSteps;
    settings.stall_share = kStallJacobianShare;
    BodyIntegrator integ(sim.system, sim.matter, bodies, mobods, &watchdog, settings);
    integ.Initialize(state, TouchingFree(bodies, given, params.edge_slop));
    report.band_newton = integ.layout().solver == NewtonSolver::kBand;
    JacobianModel model(bodies, integ.columns(), sim.contact_force->model(), scene.gravity,
                        DamperRates{options.settle_damping, options.settle_angular_damping});
    model.SetSettling(settling);
    integ.UseModel(&model);
    integ.SetAudit(audit);

    bool in_settle = settling;
    std::deque<std::pair<int64_t, int64_t>> progress{{0, 0}};  // (steps, jacobians) per check
    const int checks =
        static_cast<int>(std::ceil(options.simulated_time / options.check_interval - kTimeSlack));
    for (int step = 1; step <= checks && !violation; ++step) {
      const double t = std::min(options.simulated_time, step * options.check_interval);
      // The counters are read after every step, and also when the step throws, so that a
      // failed or aborted attempt reports what it cost.
      auto record = [&] {
        report.simulated_time = integ.time();
        report.steps = integ.steps();
        report.realizations = integ.realizations() - (audit != nullptr ? audit->realizations : 0);
        report.jacobians = integ.jacobians();
        if (audit != nullptr) audit->fallbacks = integ.fallbacks();
        report.jacobian_realizations = integ.jacobian_realizations();
        report.factorizations = integ.factorizations();
      };
      try {
        integ.StepTo(t);
      } catch (...) {
        record();
        stalled = integ.stalled();
        throw;
      }
      record();
      if (cancel.cancelled()) return Fail(ErrorCode::kCancelled, "stability check cancelled");
      if (wall_seconds() > options.max_wall_time_s || report.steps > options.max_steps) {
        report.verdict = Verdict::kUndecided;
        report.reason = "budget exceeded at t=" + ShortNumber(report.simulated_time) + " s (" +
                        std::to_string(report.steps) + " steps)";
        break;
      }
      // Stalled over the last kStallMinSteps steps or more (the start of a check builds many
      // matrices while the contacts engage, so the whole count would hide a later stall).
      progress.emplace_back(report.steps, report.jacobians);
      while (progress.size() > 1 && report.steps - progress[1].first >= kStallMinSteps)
        progress.pop_front();
      const int64_t window_steps = report.steps - progress.front().first;
      const int64_t window_jacobians = report.jacobians - progress.front().second;
      if (window_steps >= kStallMinSteps &&
          window_jacobians > kStallJacobianShare * static_cast<double>(window_steps)) {
        report.verdict = Verdict::kUndecided;
        report.reason = "the Newton iteration stalled at t=" + ShortNumber(report.simulated_time) +
                        " s (" + std::to_string(report.jacobians) + " Newton matrices in " +
                        std::to_string(report.steps) + " steps)";
        break;
      }
      // Judge.
      const CheckPhase phase = in_settle        ? CheckPhase::kSettle
                               : step == checks ? CheckPhase::kEnd
                                                : CheckPhase::kRun;
      violation = judge.Check(phase, Motions(sim, bodies, mobods, integ.state()));
      if (violation) break;
      // The settle ends at the first check at or after settle_time, or when a body is driven:
      // start again from rest without the damper.
      if (in_settle && (t >= options.settle_time - kTimeSlack || judge.driven())) {
        SimTK::State& us = integ.ReportedState();
        us.updU() = 0;
        sim.damper->disable(us);
        model.SetSettling(false);
        sim.contact_force->SetHuntCrossley(options.hunt_crossley);
        integ.Restart();
        const SimTK::State& rs = integ.state();
        sim.system.realize(rs, SimTK::Stage::Position);
        judge.StartRun(MassCentreHeights(sim, bodies, mobods, rs));
        in_settle = false;
      }
    }
  } catch (const Abort& abort) {
    if (abort.cancelled) return Fail(ErrorCode::kCancelled, "stability check cancelled");
    report.verdict = Verdict::kUndecided;
    report.reason = "wall-time budget exceeded at t=" + ShortNumber(report.simulated_time) + " s";
  } catch (const std::exception& e) {
    if (watchdog.cancelled()) return Fail(ErrorCode::kCancelled, "stability check cancelled");
    report.verdict = Verdict::kUndecided;
    if (watchdog.expired()) {
      report.reason = "wall-time budget exceeded at t=" + ShortNumber(report.simulated_time) + " s";
    } else if (stalled) {
      report.reason = "the Newton iteration stalled after t=" + ShortNumber(report.simulated_time) +
                      " s (" + std::to_string(report.jacobians) + " Newton matrices in " +
                      std::to_string(report.steps) + " steps)";
    } else {
      report.reason =
          "integration failed after t=" + ShortNumber(report.simulated_time) + " s: " + e.what();
    }
  }
  report.max_linear_speed = judge.max_linear_speed();
  report.max_angular_speed = judge.max_angular_speed();
  if (violation) {
    report.verdict = Verdict::kUnstable;
    report.first_mover = scene.bodies[bodies[violation->body].scene_index].id;
    report.reason = violation->reason + " at t=" + ShortNumber(report.simulated_time) + " s";
  } else if (report.verdict != Verdict::kUndecided) {
    report.verdict = Verdict::kStable;
  }
  report.stable = report.verdict == Verdict::kStable;
  report.wall_time = wall_seconds();
  return report;
}

}  // namespace dismantle
