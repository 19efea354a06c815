// Compiled as C++17 and without NDEBUG, like every Simbody file (see CMakeLists.txt).
#include "core/physics/cpodes_driver.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

#include "core/physics/islands.h"

namespace dismantle {
namespace {

// Layouts of the two CPodes (SUNDIALS) C types a Jacobian function receives, as compiled into
// Simbody 3.7's SimTKmath: SUNDIALS' dense or band matrix, and SimTK's N_Vector, whose content
// holds a SimTK::Vector. SimTKcpodes.h passes the Jacobian function as void*, so nothing
// declares them.
struct DlsMatLayout {
  int type, m, n, ldim, mu, ml, s_mu;
  double* data;
  int ldata;
  double** cols;
};
struct NVectorContentLayout {
  bool treat_as_const;
  bool own_vector;
  SimTK::Vector* data;
};
struct NVectorLayout {
  NVectorContentLayout* content;
  void* ops;
};
SimTK::Vector& VectorOf(void* n_vector) {
  return *static_cast<NVectorLayout*>(n_vector)->content->data;
}

constexpr int kFreeQ = 7;
// The absolute tolerance is this fraction of the relative one (as SimTK::CPodesIntegrator).
constexpr double kAbsoluteAccuracy = 0.1;
constexpr int kFreeU = 6;
// CPodes' Newton iteration converges when the correction is below this fraction of the
// error test's tolerance (Simbody's CPodesIntegrator uses the same).
constexpr double kNonlinearConvergence = 0.01;
// Increments of the difference quotients, as fractions: rotations of 1e-8 rad and translations
// of 1e-8 body sizes keep eight digits of the vertices; velocity changes of a thousandth of the
// friction's transition speed keep the friction linear and well above the rounding.
constexpr double kVelocityIncrement = 1e-3;
// Bodies smaller than this (m) get the increments of a body this size.
constexpr double kSmallestBody = 1e-4;
// CPodes' own increments (cpDlsDenseDQJac): srur |y_j|, at least this x |h| uround n fnorm /
// ewt_j, or 1 / ewt_j when f vanishes.
constexpr double kMinIncrementFactor = 1000.0;

void CheckStatus(int status, const char* what) {
  if (status != SimTK::CPodes::Success) {
    throw std::runtime_error(std::string("CPodes ") + what + " failed");
  }
}

}  // namespace

BodyIntegrator::BodyIntegrator(const SimTK::MultibodySystem& system,
                               const SimTK::SimbodyMatterSubsystem& matter,
                               const std::vector<BodyModel>& bodies,
                               const std::vector<SimTK::MobilizedBodyIndex>& mobods,
                               const Watchdog* watchdog, const IntegratorSettings& settings)
    : system_(system),
      matter_(matter),
      bodies_(bodies),
      mobods_(mobods),
      watchdog_(watchdog),
      settings_(settings),
      rel_tol_(settings.accuracy),
      abs_tol_(kAbsoluteAccuracy * settings.accuracy),
      cpodes_(SimTK::CPodes::ExplicitODE, SimTK::CPodes::BDF, SimTK::CPodes::Newton) {
  cpodes_.setMaxOrd(settings.max_order);
}

void BodyIntegrator::Initialize(const SimTK::State& state,
                                const std::vector<std::vector<bool>>& touching) {
  state_ = state;
  report_ = state;
  const int ny = state_.getNY();
  inc_floor_.assign(ny, 0.0);
  for (size_t k = 0; k < bodies_.size(); ++k) {
    const BodyModel& b = bodies_[k];
    if (b.fixed) continue;
    const SimTK::MobilizedBody& mb = matter_.getMobilizedBody(mobods_[k]);
    const BodyColumns c{mb.getFirstQIndex(state_), mb.getNumQ(state_),
                        state_.getNQ() + mb.getFirstUIndex(state_), mb.getNumU(state_)};
    columns_.push_back(c);
    position_scale_.push_back(b.geometry->radius);
    // The smallest increments that still resolve a change: CPodes' own minimum shrinks with
    // the step and vanishes for coordinates that are zero (a quaternion component, a body at
    // x = 0, a body at rest), and a change below the rounding of the contact geometry or of the
    // summed forces differences noise.
    const double size = std::max(b.geometry->radius, kSmallestBody);
    const double srur = std::sqrt(std::numeric_limits<double>::epsilon());
    if (c.nq == kFreeQ && c.nu == kFreeU) {
      for (int i = 0; i < 4; ++i)
        inc_floor_[c.q + i] = srur;
      for (int i = 4; i < 7; ++i)
        inc_floor_[c.q + i] = srur * size;
      for (int i = 0; i < 3; ++i) {
        inc_floor_[c.u + i] = kVelocityIncrement * settings_.transition_velocity / size;
        inc_floor_[c.u + 3 + i] = kVelocityIncrement * settings_.transition_velocity;
      }
    }
  }
  layout_ =
      settings_.band ? NewtonLayout::Cheapest(ny, columns_, touching) : NewtonLayout::Dense(ny);
  y_.resize(ny);
  yp_.resize(ny);
  y_state_.resize(ny);
  f_state_.resize(ny);
  fy_state_.resize(ny);
  scratch_.resize(ny);
  inc_.assign(ny, 0.0);
  system_.realize(state_, SimTK::Stage::Acceleration);
  SimTK::Vector y0(ny), yd0(ny);
  ToSolver(state_.getY(), y0);
  ToSolver(state_.getYDot(), yd0);
  CheckStatus(cpodes_.init(*this, state_.getTime(), y0, yd0, SimTK::CPodes::WeightFunction,
                           rel_tol_, &abs_tol_),
              "init");
  if (layout_.solver == NewtonSolver::kBand) {
    CheckStatus(cpodes_.lapackBand(ny, layout_.upper, layout_.lower), "lapackBand");
    CheckStatus(cpodes_.dlsSetJacFn(reinterpret_cast<void*>(&BodyIntegrator::BandJacobian), this),
                "dlsSetJacFn");
  } else {
    CheckStatus(cpodes_.lapackDense(ny), "lapackDense");
    CheckStatus(cpodes_.dlsSetJacFn(reinterpret_cast<void*>(&BodyIntegrator::DenseJacobian), this),
                "dlsSetJacFn");
  }
  CheckStatus(cpodes_.setNonlinConvCoef(kNonlinearConvergence), "setNonlinConvCoef");
  CheckStatus(cpodes_.projDefine(), "projDefine");
  CheckStatus(
      cpodes_.setMaxNumSteps(static_cast<int>(std::min<int64_t>(settings_.max_steps, 1 << 30))),
      "setMaxNumSteps");
  CheckStatus(cpodes_.setEwtFn(), "setEwtFn");
  y_ = y0;
  time_ = state_.getTime();
  Report();
}

SimTK::State& BodyIntegrator::ReportedState() {
  state_.updTime() = time_;
  state_.updY() = report_.getY();
  return state_;
}

void BodyIntegrator::Restart() {
  steps_before_ = steps();
  factorizations_before_ = factorizations();
  system_.realize(state_, SimTK::Stage::Acceleration);
  SimTK::Vector y0(state_.getNY()), yd0(state_.getNY());
  ToSolver(state_.getY(), y0);
  ToSolver(state_.getYDot(), yd0);
  CheckStatus(cpodes_.reInit(*this, state_.getTime(), y0, yd0, SimTK::CPodes::WeightFunction,
                             rel_tol_, &abs_tol_),
              "reInit");
  report_ = state_;
  time_ = state_.getTime();
  y_ = y0;
  Report();
}

void BodyIntegrator::StepTo(double t) {
  if (t > time_) {
    double tret = time_;
    const int status = cpodes_.step(t, &tret, y_, yp_, SimTK::CPodes::Normal);
    if (status < 0) {
      throw std::runtime_error("CPodes step failed with status " + std::to_string(status));
    }
    time_ = tret;
  }
  Report();
}

int64_t BodyIntegrator::factorizations() {
  int n = 0;
  cpodes_.getNumLinSolvSetups(&n);
  return factorizations_before_ + n;
}

int64_t BodyIntegrator::steps() {
  int n = 0;
  cpodes_.getNumSteps(&n);
  return steps_before_ + n;
}

void BodyIntegrator::ToSolver(const SimTK::Vector& state_order, SimTK::Vector& solver_order) const {
  solver_order.resize(state_order.size());
  for (int k = 0; k < state_order.size(); ++k)
    solver_order[layout_.to_solver[k]] = state_order[k];
}

void BodyIntegrator::ToState(const SimTK::Vector& solver_order, SimTK::Vector& state_order) const {
  state_order.resize(solver_order.size());
  for (int k = 0; k < solver_order.size(); ++k)
    state_order[k] = solver_order[layout_.to_solver[k]];
}

// Error weights 1 / (rtol |y_i| + atol), as CPodes' own, except for positions: their tolerance
// is relative to the body's size instead of to its distance from the origin, so that a scene
// integrates alike wherever it sits (a body 0.5 m from the origin was allowed ten times the
// error of one at 5 cm, and drifted).
int BodyIntegrator::weight(const SimTK::Vector& y, SimTK::Vector& weights) const {
  weights.resize(y.size());
  for (int i = 0; i < y.size(); ++i)
    weights[i] = 1.0 / (rel_tol_ * std::abs(y[i]) + abs_tol_);
  for (size_t f = 0; f < columns_.size(); ++f) {
    const BodyColumns& c = columns_[f];
    if (c.nq != kFreeQ) continue;
    for (int k = 4; k < 7; ++k)
      weights[layout_.to_solver[c.q + k]] = 1.0 / (rel_tol_ * position_scale_[f] + abs_tol_);
  }
  return 0;
}

int BodyIntegrator::EvaluateState(double t, const SimTK::Vector& y_state) const {
  ++realizations_;
  try {
    state_.updTime() = t;
    state_.updY() = y_state;
    system_.realize(state_, SimTK::Stage::Acceleration);
  } catch (...) {
    return Failure();
  }
  f_state_ = state_.getYDot();
  return SimTK::CPodes::Success;
}

int BodyIntegrator::explicitODE(SimTK::Real t, const SimTK::Vector& y, SimTK::Vector& ydot) const {
  ToState(y, scratch_);
  const int status = EvaluateState(t, scratch_);
  if (status != SimTK::CPodes::Success) return status;
  ToSolver(f_state_, ydot);
  return SimTK::CPodes::Success;
}

// Normalises the quaternions and removes the normal part of the error estimate, as
// SimTK::CPodesIntegrator does after every step.
int BodyIntegrator::project(SimTK::Real t, const SimTK::Vector& y, SimTK::Vector& ycorr,
                            SimTK::Real, SimTK::Vector& err) const {
  try {
    ToState(y, scratch_);
    state_.updTime() = t;
    state_.updY() = scratch_;
    system_.realize(state_, SimTK::Stage::Position);
    const int nq = state_.getNQ();
    SimTK::Vector err_state, q_err;
    if (err.size() > 0) {
      ToState(err, err_state);
      q_err = err_state(0, nq);
    }
    SimTK::ProjectOptions options(rel_tol_);
    options.setOption(SimTK::ProjectOptions::LocalOnly);
    SimTK::ProjectResults results;
    system_.projectQ(state_, q_err, options, results);
    if (results.getExitStatus() != SimTK::ProjectResults::Succeeded) {
      return SimTK::CPodes::RecoverableError;
    }
    if (err.size() > 0) {
      err_state(0, nq) = q_err;
      ToSolver(err_state, err);
    }
  } catch (...) {
    return Failure();
  }
  ToSolver(state_.getY(), ycorr);
  ycorr -= y;
  return SimTK::CPodes::Success;
}

// The watchdog's abort passes through Simbody as some exception: stop for good then.
int BodyIntegrator::Failure() const {
  if (watchdog_->cancelled() || watchdog_->expired()) return SimTK::CPodes::UnrecoverableError;
  return SimTK::CPodes::RecoverableError;
}

void BodyIntegrator::Report() {
  report_.updTime() = time_;
  ToState(y_, scratch_);
  report_.updY() = scratch_;
  system_.realize(report_, SimTK::Stage::Position);
  system_.projectQ(report_, rel_tol_);
  system_.realize(report_, SimTK::Stage::Velocity);
}

int BodyIntegrator::DenseJacobian(int n, double t, void* y_vector, void* fy_vector,
                                  void* jac_matrix, void* self_pointer, void* tmp1, void*, void*) {
  auto* self = static_cast<BodyIntegrator*>(self_pointer);
  auto* jac = static_cast<DlsMatLayout*>(jac_matrix);
  // The layouts above are Simbody 3.7's; a SimTKmath built otherwise fails here, loudly (the
  // check then ends with an error), instead of filling memory it does not understand.
  if (jac->m != n || jac->n != n || jac->ldim != n || jac->cols == nullptr ||
      jac->cols[0] != jac->data || VectorOf(y_vector).size() != n ||
      VectorOf(fy_vector).size() != n || VectorOf(tmp1).size() != n ||
      self->layout_.solver != NewtonSolver::kDense) {
    std::fprintf(stderr,
                 "dismantle: CPodes' dense Jacobian arguments do not have Simbody 3.7's layout\n");
    return SimTK::CPodes::UnrecoverableError;
  }
  NewtonMatrix matrix(self->layout_, jac->cols, n, 0);
  return self->DoJacobian(t, VectorOf(y_vector), VectorOf(fy_vector), &matrix);
}

int BodyIntegrator::BandJacobian(int n, int mupper, int mlower, double t, void* y_vector,
                                 void* fy_vector, void* jac_matrix, void* self_pointer, void* tmp1,
                                 void*, void*) {
  auto* self = static_cast<BodyIntegrator*>(self_pointer);
  auto* jac = static_cast<DlsMatLayout*>(jac_matrix);
  const NewtonLayout& layout = self->layout_;
  if (layout.solver != NewtonSolver::kBand || mupper != layout.upper || mlower != layout.lower ||
      jac->m != n || jac->n != n || jac->mu != mupper || jac->ml != mlower ||
      jac->s_mu != std::min(n - 1, mupper + mlower) || jac->ldim != jac->s_mu + mlower + 1 ||
      jac->cols == nullptr || jac->cols[0] != jac->data || VectorOf(y_vector).size() != n ||
      VectorOf(fy_vector).size() != n || VectorOf(tmp1).size() != n) {
    std::fprintf(stderr,
                 "dismantle: CPodes' band Jacobian arguments do not have Simbody 3.7's layout\n");
    return SimTK::CPodes::UnrecoverableError;
  }
  NewtonMatrix matrix(layout, jac->cols, jac->ldim, jac->s_mu);
  return self->DoJacobian(t, VectorOf(y_vector), VectorOf(fy_vector), &matrix);
}

int BodyIntegrator::DoJacobian(double t, const SimTK::Vector& y, const SimTK::Vector& fy,
                               NewtonMatrix* matrix) {
  ++jacobians_;
  // A stalled Newton iteration shows here first: CPodes builds a matrix at nearly every step,
  // long before the next check time returns.
  if (settings_.stall_steps > 0) {
    const int64_t s = steps();
    if (s - stall_from_.first >= settings_.stall_steps) {
      if (static_cast<double>(jacobians_ - stall_from_.second) >
          settings_.stall_share * static_cast<double>(s - stall_from_.first)) {
        stalled_ = true;
        return SimTK::CPodes::UnrecoverableError;
      }
      stall_from_ = {s, jacobians_};
    }
  }
  const int n = y.size();
  SimTK::Vector ewt(n);
  cpodes_.getErrWeights(ewt);
  double h = 0.0;
  cpodes_.getCurrentStep(&h);
  // CPodes' increments: srur |y_j|, at least min_inc / ewt_j.
  const double uround = std::numeric_limits<double>::epsilon();
  const double srur = std::sqrt(uround);
  double fnorm = 0.0;
  for (int i = 0; i < n; ++i)
    fnorm += (fy[i] * ewt[i]) * (fy[i] * ewt[i]);
  fnorm = std::sqrt(fnorm / n);
  const double min_inc =
      fnorm != 0.0 ? kMinIncrementFactor * std::abs(h) * uround * n * fnorm : 1.0;
  ToState(y, y_state_);
  ToState(fy, fy_state_);
  for (int j = 0; j < n; ++j) {
    const double ewt_j = ewt[layout_.to_solver[j]];
    inc_[j] = std::max({srur * std::abs(y_state_[j]), min_inc / ewt_j, inc_floor_[j]});
  }
  matrix->Clear();
  const int64_t dropped_before = matrix->dropped();

  // The model is moved to y in any case: its poses give the touching bodies.
  bool model_agrees = false;
  if (model_ != nullptr) {
    y_model_.assign(&y_state_[0], &y_state_[0] + n);
    fy_model_.assign(&fy_state_[0], &fy_state_[0] + n);
    model_agrees = model_->SetBase(y_model_.data(), fy_model_.data());
  }
  if (model_agrees && settings_.jacobian != NewtonJacobian::kSimbody) {
    try {
      model_->Fill(y_model_.data(), inc_, matrix, *watchdog_);
    } catch (const Abort&) {
      return SimTK::CPodes::UnrecoverableError;
    }
    dropped_ += matrix->dropped() - dropped_before;
    if (settings_.jacobian == NewtonJacobian::kAudited && audit_ != nullptr) {
      return Audit(t, *matrix);
    }
    return SimTK::CPodes::Success;
  }
  ++fallbacks_;
  const int64_t before = realizations_;
  const int status = DifferenceSimbody(
      t,
      model_ != nullptr ? model_->Touching(settings_.touch_margin)
                        : TouchingFree(bodies_, GivenPoses(bodies_), settings_.touch_margin),
      matrix);
  jacobian_realizations_ += realizations_ - before;
  dropped_ += matrix->dropped() - dropped_before;
  return status;
}

// Differences Simbody too, at the model's contacts, and compares entry by entry: the largest
// difference in a column over (that column's largest entry + 1e-4 x the matrix's largest).
int BodyIntegrator::Audit(double t, const NewtonMatrix& matrix) {
  const int n = y_state_.size();
  const NewtonLayout dense = NewtonLayout::Dense(n);
  std::vector<double> data(static_cast<size_t>(n) * n, 0.0);
  std::vector<double*> cols(n);
  for (int j = 0; j < n; ++j)
    cols[j] = data.data() + static_cast<size_t>(j) * n;
  NewtonMatrix reference(dense, cols.data(), n, 0);
  const int64_t before = realizations_;
  const int status = DifferenceSimbody(t, model_->Touching(settings_.touch_margin), &reference);
  audit_->realizations += realizations_ - before;
  if (status != SimTK::CPodes::Success) return status;
  double largest = 0.0;
  for (double x : data)
    largest = std::max(largest, std::abs(x));
  for (int j = 0; j < n; ++j) {
    double col_max = 0.0, diff = 0.0;
    for (int i = 0; i < n; ++i) {
      if (!layout_.Holds(layout_.to_solver[i], layout_.to_solver[j])) continue;
      col_max = std::max(col_max, std::abs(cols[j][i]));
      diff = std::max(diff, std::abs(cols[j][i] - matrix.Get(i, j)));
    }
    constexpr double kScaleFloor = 1e-4;
    audit_->max_error = std::max(audit_->max_error, diff / (col_max + kScaleFloor * largest));
  }
  ++audit_->compared;
  return SimTK::CPodes::Success;
}

// The Newton matrix by differencing Simbody at y_state_ (fy_state_, inc_): the columns of bodies
// more than two contacts apart are moved together (a distance-2 colouring of `touching`,
// greedy in body order), and each column keeps only the rows of its body and of the bodies it
// touches.
int BodyIntegrator::DifferenceSimbody(double t, const std::vector<std::vector<bool>>& touching,
                                      NewtonMatrix* matrix) {
  const size_t nb = touching.size();
  std::vector<int> colour(nb, -1);
  int colours = 0;
  for (size_t b = 0; b < nb; ++b) {
    std::vector<bool> used(nb, false);
    for (size_t c = 0; c < b; ++c) {
      bool near = false;
      for (size_t k = 0; k < nb && !near; ++k)
        near = touching[b][k] && touching[c][k];
      if (near) used[colour[c]] = true;
    }
    int pick = 0;
    while (used[pick])
      ++pick;
    colour[b] = pick;
    colours = std::max(colours, pick + 1);
  }
  // Rows of a body: its q's and u's.
  auto for_rows = [this](size_t b, auto&& fn) {
    const BodyColumns& c = columns_[b];
    for (int i = 0; i < c.nq; ++i)
      fn(c.q + i);
    for (int i = 0; i < c.nu; ++i)
      fn(c.u + i);
  };
  constexpr int kPerBody = kFreeQ + kFreeU;
  std::vector<int> cols;
  std::vector<double> saved;
  std::vector<size_t> owners;
  SimTK::Vector& y = y_state_;
  for (int g = 0; g < colours; ++g) {
    for (int local = 0; local < kPerBody; ++local) {
      cols.clear();
      saved.clear();
      owners.clear();
      for (size_t b = 0; b < nb; ++b) {
        if (colour[b] != g) continue;
        const BodyColumns& c = columns_[b];
        int j = -1;
        if (local < c.nq) {
          j = c.q + local;
        } else if (local - c.nq < c.nu) {
          j = c.u + (local - c.nq);
        }
        if (j < 0) continue;
        cols.push_back(j);
        saved.push_back(y[j]);
        owners.push_back(b);
        y[j] += inc_[j];
      }
      if (cols.empty()) continue;
      const int status = EvaluateState(t, y);
      for (size_t k = 0; k < cols.size(); ++k)
        y[cols[k]] = saved[k];
      if (status != SimTK::CPodes::Success) return status;
      for (size_t k = 0; k < cols.size(); ++k) {
        const int j = cols[k];
        const double inv = 1.0 / inc_[j];
        for (size_t r = 0; r < nb; ++r) {
          if (!touching[owners[k]][r]) continue;
          for_rows(r, [&](int i) {
            matrix->Set(i, j, (f_state_[i] - fy_state_[i]) * inv);
          });
        }
      }
    }
  }
  return SimTK::CPodes::Success;
}

}  // namespace dismantle
