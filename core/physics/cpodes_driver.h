#pragma once
// The integrator of a check: CPodes (BDF, Newton) driven directly instead of through
// SimTK::CPodesIntegrator, set up as that class sets it up, for the Newton matrix's sake:
// - it is built from the Jacobian model (jacobian_model.h), or by differencing Simbody with
//   the columns of bodies more than two contacts apart moved together (a distance-2 colouring
//   of the contact graph), each column keeping only its body's rows and its neighbours' rows;
// - it is factored as a band of the body-ordered state when that is cheaper (newton_matrix.h).
// Includes Simbody: only for the C++17 physics library's Simbody files.

#include <Simbody.h>

#include <cstdint>
#include <utility>
#include <vector>

#include "core/physics/body_model.h"
#include "core/physics/jacobian_model.h"
#include "core/physics/newton_matrix.h"
#include "core/physics/stability.h"
#include "core/physics/watchdog.h"

namespace dismantle {

/// How the Newton matrix is built.
enum class NewtonJacobian {
  kModel,    ///< from the Jacobian model; by differencing Simbody when the model disagrees
  kSimbody,  ///< by differencing Simbody (colouring of the contact graph)
  kAudited,  ///< as kModel, and also by differencing Simbody, compared into a JacobianAudit
};

struct IntegratorSettings {
  double accuracy = 1e-3;  ///< relative; absolute is a tenth of it
  int max_order = 2;
  int64_t max_steps = 2000000;
  double touch_margin = 1e-4;         ///< bodies whose boxes are this close touch, m
  double transition_velocity = 1e-4;  ///< sets the smallest velocity increments, m/s
  bool band = true;                   ///< a band Newton matrix when cheaper (else dense)
  NewtonJacobian jacobian = NewtonJacobian::kModel;
  /// Stall test: over windows of this many steps (0: off), more Newton matrices than
  /// stall_share of the steps end the integration (stalled()).
  int64_t stall_steps = 0;
  double stall_share = 1.0;
};

class BodyIntegrator final : public SimTK::CPodesSystem {
 public:
  BodyIntegrator(const SimTK::MultibodySystem& system, const SimTK::SimbodyMatterSubsystem& matter,
                 const std::vector<BodyModel>& bodies,
                 const std::vector<SimTK::MobilizedBodyIndex>& mobods, const Watchdog* watchdog,
                 const IntegratorSettings& settings);

  /// Starts from `state` (realized to Velocity at least); `touching` (over the free bodies)
  /// orders the band.
  void Initialize(const SimTK::State& state, const std::vector<std::vector<bool>>& touching);

  /// The state at the last reported time (its discrete variables those of the integration);
  /// change it, then call Restart(). Not the state at the end of the last internal step: at
  /// rest CPodes steps far past the reported time (even past the end of the check), and a
  /// restart from there would skip that stretch with an extrapolated state.
  SimTK::State& ReportedState();
  /// Restarts the integration from the (modified) reported state.
  void Restart();
  /// Integrates to `t` (interpolating when the last internal step went past it). Throws
  /// std::runtime_error when CPodes fails.
  void StepTo(double t);

  /// The state at the last reported time, realized to Velocity.
  const SimTK::State& state() const { return report_; }
  double time() const { return time_; }
  /// The free bodies' coordinates, in body order (after Initialize).
  const std::vector<BodyColumns>& columns() const { return columns_; }
  const NewtonLayout& layout() const { return layout_; }
  /// The model the Newton matrices come from (kModel, kAudited), set after Initialize.
  void UseModel(JacobianModel* model) { model_ = model; }
  /// Where kAudited records its comparison.
  void SetAudit(JacobianAudit* audit) { audit_ = audit; }

  int64_t realizations() const { return realizations_; }
  int64_t jacobians() const { return jacobians_; }
  int64_t fallbacks() const { return fallbacks_; }
  int64_t jacobian_realizations() const { return jacobian_realizations_; }
  /// The stall test ended the integration.
  bool stalled() const { return stalled_; }
  /// Nonzero Newton matrix entries the band could not hold.
  int64_t dropped() const { return dropped_; }
  /// LU factorizations and steps since Initialize (CPodes' own counters restart at reInit).
  int64_t factorizations();
  int64_t steps();

  // SimTK::CPodesSystem, in the solver's order of the state.
  int weight(const SimTK::Vector& y, SimTK::Vector& weights) const override;
  int explicitODE(SimTK::Real t, const SimTK::Vector& y, SimTK::Vector& ydot) const override;
  int project(SimTK::Real t, const SimTK::Vector& y, SimTK::Vector& ycorr, SimTK::Real,
              SimTK::Vector& err) const override;

 private:
  static int DenseJacobian(int n, double t, void* y, void* fy, void* jac, void* self, void* tmp1,
                           void*, void*);
  static int BandJacobian(int n, int mupper, int mlower, double t, void* y, void* fy, void* jac,
                          void* self, void* tmp1, void*, void*);
  int DoJacobian(double t, const SimTK::Vector& y, const SimTK::Vector& fy, NewtonMatrix* matrix);
  int DifferenceSimbody(double t, const std::vector<std::vector<bool>>& touching,
                        NewtonMatrix* matrix);
  int Audit(double t, const NewtonMatrix& matrix);
  // ydot = f(t, y) in state order, into f_state_.
  int EvaluateState(double t, const SimTK::Vector& y_state) const;
  void ToSolver(const SimTK::Vector& state_order, SimTK::Vector& solver_order) const;
  void ToState(const SimTK::Vector& solver_order, SimTK::Vector& state_order) const;
  int Failure() const;
  void Report();

  const SimTK::MultibodySystem& system_;
  const SimTK::SimbodyMatterSubsystem& matter_;
  const std::vector<BodyModel>& bodies_;
  const std::vector<SimTK::MobilizedBodyIndex>& mobods_;
  const Watchdog* watchdog_;
  IntegratorSettings settings_;
  double rel_tol_;
  double abs_tol_;
  NewtonLayout layout_;
  std::vector<double> inc_floor_;       // per state entry
  std::vector<double> inc_;             // per state entry, scratch
  std::vector<double> position_scale_;  // per free body: its size, m
  SimTK::CPodes cpodes_;
  std::vector<BodyColumns> columns_;                   // per free body, in body order
  mutable SimTK::State state_;                         // every evaluation's state
  SimTK::State report_;                                // the reported state
  SimTK::Vector y_, yp_;                               // solver order
  mutable SimTK::Vector y_state_, f_state_, scratch_;  // state order
  SimTK::Vector fy_state_;
  std::vector<double> y_model_, fy_model_;
  double time_ = 0.0;
  mutable int64_t realizations_ = 0;
  int64_t jacobians_ = 0;
  int64_t jacobian_realizations_ = 0;
  int64_t fallbacks_ = 0;
  int64_t dropped_ = 0;
  int64_t steps_before_ = 0;
  int64_t factorizations_before_ = 0;
  JacobianModel* model_ = nullptr;
  JacobianAudit* audit_ = nullptr;
  std::pair<int64_t, int64_t> stall_from_{0, 0};  // (steps, jacobians) at the window's start
  bool stalled_ = false;
};

}  // namespace dismantle
