#include "core/physics/jacobian_model.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "core/physics/islands.h"

namespace dismantle {

using Eigen::Matrix3d;
using Eigen::Vector3d;

namespace {

constexpr int kFreeQ = 7;  // quaternion + origin position
constexpr int kFreeU = 6;  // angular + origin velocity

Matrix3d Cross(const Vector3d& c) {
  Matrix3d m;
  m << 0, -c.z(), c.y(), c.z(), 0, -c.x(), -c.y(), c.x(), 0;
  return m;
}

}  // namespace

JacobianModel::JacobianModel(const std::vector<BodyModel>& bodies,
                             const std::vector<BodyColumns>& columns, const ContactModel& live,
                             const Vector3d& gravity, DamperRates damper)
    : bodies_(bodies),
      poses_(GivenPoses(bodies)),
      columns_(columns),
      live_(live),
      contact_(live.params()),
      gravity_(gravity),
      damper_(damper) {
  for (size_t i = 0; i < bodies_.size(); ++i) {
    if (!bodies_[i].fixed) free_.push_back(i);
  }
  const size_t n = bodies_.size();
  base_pairs_.assign(n * n, PairWrench());
  contact_wrench_.assign(n, Vector6d::Zero());
  delta_.assign(n, Vector6d::Zero());
  own_.resize(free_.size());
}

bool JacobianModel::SetBase(const double* y, const double* fy) {
  contact_.SetHuntCrossley(live_.hunt_crossley());
  if (columns_.size() != free_.size()) return false;
  for (const BodyColumns& c : columns_) {
    if (c.nq != kFreeQ || c.nu != kFreeU) return false;
  }
  for (size_t f = 0; f < free_.size(); ++f)
    SetBody(f, y);
  const size_t n = bodies_.size();
  std::fill(contact_wrench_.begin(), contact_wrench_.end(), Vector6d::Zero());
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i; j < n; ++j) {
      PairWrench& w = base_pairs_[i * n + j];
      w = PairWrench();
      if (i == j ? (bodies_[i].fixed || !contact_.params().ground)
                 : (bodies_[i].fixed && bodies_[j].fixed)) {
        continue;
      }
      const std::vector<ContactPoint>& points = contact_.Points(bodies_, poses_, i, j);
      w.touching = !points.empty();
      if (!w.touching) continue;
      PairForces(i, j, points, &w);
      contact_wrench_[i] += w.on_i;
      if (i != j) contact_wrench_[j] += w.on_j;
    }
  }
  double scale = 0.0, error = 0.0;
  for (size_t f = 0; f < free_.size(); ++f) {
    own_[f] = Evaluate(free_[f], contact_wrench_[free_[f]], y, columns_[f]);
    const BodyColumns& c = columns_[f];
    for (int k = 0; k < kFreeQ; ++k) {
      scale = std::max(scale, std::abs(fy[c.q + k]));
      error = std::max(error, std::abs(fy[c.q + k] - own_[f].qdot[k]));
    }
    for (int k = 0; k < kFreeU; ++k) {
      scale = std::max(scale, std::abs(fy[c.u + k]));
      error = std::max(error, std::abs(fy[c.u + k] - own_[f].udot[k]));
    }
  }
  // The accelerations are sums of forces as large as the weights they balance: compare at
  // gravity's scale at least.
  constexpr double kAgreement = 1e-6;
  constexpr double kFloor = 1e-12;
  return error <= kAgreement * std::max(scale, gravity_.norm()) + kFloor;
}

std::vector<std::vector<bool>> JacobianModel::Touching(double margin) const {
  return TouchingFree(bodies_, poses_, margin);
}

std::vector<double> JacobianModel::BaseDerivative(int n) const {
  std::vector<double> ydot(n, 0.0);
  for (size_t f = 0; f < free_.size(); ++f) {
    const BodyColumns& c = columns_[f];
    for (int k = 0; k < kFreeQ; ++k)
      ydot[c.q + k] = own_[f].qdot[k];
    for (int k = 0; k < kFreeU; ++k)
      ydot[c.u + k] = own_[f].udot[k];
  }
  return ydot;
}

void JacobianModel::Fill(double* y, const std::vector<double>& inc, NewtonMatrix* matrix,
                         const Watchdog& watchdog) {
  for (size_t f = 0; f < free_.size(); ++f) {
    watchdog.Check();
    for (int local = 0; local < kFreeQ + kFreeU; ++local)
      FillColumn(f, local, y, inc, matrix);
  }
}

void JacobianModel::FillColumn(size_t f, int local, double* y, const std::vector<double>& inc,
                               NewtonMatrix* matrix) {
  const size_t n = bodies_.size();
  const bool position = local < kFreeQ;
  const BodyColumns& c = columns_[f];
  const int j = position ? c.q + local : c.u + (local - kFreeQ);
  const size_t m = free_[f];
  BodyPose& pose = poses_[m];
  const Matrix3d saved_R = pose.R;
  const Vector3d saved_p = pose.p, saved_w = pose.w, saved_v = pose.v;
  const double saved = y[j];
  y[j] += inc[j];
  SetBody(f, y);
  // The pairs of the moved body change; nothing else does.
  touched_.clear();
  delta_[m].setZero();
  for (size_t x = 0; x < n; ++x) {
    const size_t i = std::min(m, x), k = std::max(m, x);
    if (x == m && !contact_.params().ground) continue;
    const PairWrench& base = base_pairs_[i * n + k];
    const std::vector<ContactPoint>* points = nullptr;
    if (position) {
      contact_.ComputePoints(bodies_, poses_, i, k, &scratch_points_);
      points = &scratch_points_;
    } else {
      if (!base.touching) continue;
      points = &contact_.Points(bodies_, poses_, i, k);  // the pose is the base's: cached
    }
    if (points->empty() && !base.touching) continue;
    PairWrench now;
    if (!points->empty()) PairForces(i, k, *points, &now);
    const Vector6d& now_m = m == i ? now.on_i : now.on_j;
    const Vector6d& base_m = m == i ? base.on_i : base.on_j;
    delta_[m] += now_m - base_m;
    if (x != m && !bodies_[x].fixed) {
      const Vector6d& now_x = x == i ? now.on_i : now.on_j;
      const Vector6d& base_x = x == i ? base.on_i : base.on_j;
      delta_[x] = now_x - base_x;  // one moved body per partner
      touched_.push_back(x);
    }
  }
  const double inv = 1.0 / inc[j];
  const Derivative moved = Evaluate(m, contact_wrench_[m] + delta_[m], y, c);
  for (int k = 0; k < kFreeQ; ++k)
    matrix->Set(c.q + k, j, (moved.qdot[k] - own_[f].qdot[k]) * inv);
  for (int k = 0; k < kFreeU; ++k)
    matrix->Set(c.u + k, j, (moved.udot[k] - own_[f].udot[k]) * inv);
  for (size_t x : touched_) {
    const size_t fx = FreeOrdinal(x);
    const Vector6d du = own_[fx].minv * delta_[x];
    const BodyColumns& cx = columns_[fx];
    for (int k = 0; k < kFreeU; ++k)
      matrix->Set(cx.u + k, j, du[k] * inv);
  }
  y[j] = saved;
  pose.w = saved_w;
  pose.v = saved_v;
  MoveBody(bodies_[m], saved_R, saved_p, &pose);
}

size_t JacobianModel::FreeOrdinal(size_t body) const {
  return static_cast<size_t>(std::lower_bound(free_.begin(), free_.end(), body) - free_.begin());
}

// Pose and velocity of free body f from y, re-posing its geometry if it moved.
void JacobianModel::SetBody(size_t f, const double* y) {
  const BodyColumns& c = columns_[f];
  const size_t m = free_[f];
  Eigen::Quaterniond q(y[c.q], y[c.q + 1], y[c.q + 2], y[c.q + 3]);
  q.normalize();
  BodyPose& pose = poses_[m];
  pose.w = Vector3d(y[c.u], y[c.u + 1], y[c.u + 2]);
  pose.v = Vector3d(y[c.u + 3], y[c.u + 4], y[c.u + 5]);
  MoveBody(bodies_[m], q.toRotationMatrix(), Vector3d(y[c.q + 4], y[c.q + 5], y[c.q + 6]), &pose);
}

void JacobianModel::PairForces(size_t i, size_t j, const std::vector<ContactPoint>& points,
                               PairWrench* w) {
  contact_.Apply(bodies_, poses_, i, j, points,
                 [i, w](size_t body, const Vector3d& torque, const Vector3d& force) {
                   Vector6d& target = body == i ? w->on_i : w->on_j;
                   target.head<3>() += torque;
                   target.tail<3>() += force;
                 });
}

// Newton-Euler about the body origin: M (wdot, a_o) = F - gyroscopic, with
// M = [I_o, m [c]x; -m [c]x, m 1] and c the mass centre's offset, in ground.
JacobianModel::Derivative JacobianModel::Evaluate(size_t body, const Vector6d& contact,
                                                  const double* y, const BodyColumns& c) const {
  const BodyModel& b = bodies_[body];
  const BodyPose& pose = poses_[body];
  Derivative out;
  const Vector3d w = pose.w, v = pose.v;
  const Vector3d com = pose.R * b.p_BoBcm;
  const Matrix3d I_o = pose.R * b.inertia_o * pose.R.transpose();
  Matrix6d M;
  M.topLeftCorner<3, 3>() = I_o;
  M.topRightCorner<3, 3>() = b.mass * Cross(com);
  M.bottomLeftCorner<3, 3>() = -b.mass * Cross(com);
  M.bottomRightCorner<3, 3>() = b.mass * Matrix3d::Identity();
  out.minv = M.inverse();
  Vector6d F = contact;
  const Vector3d weight = b.mass * gravity_;
  F.head<3>() += com.cross(weight);
  F.tail<3>() += weight;
  if (settling_) {
    const Vector3d f = -damper_.linear * b.mass * (v + w.cross(com));
    F.head<3>() += -damper_.angular * (I_o * w) + com.cross(f);
    F.tail<3>() += f;
  }
  F.head<3>() -= w.cross(I_o * w);
  F.tail<3>() -= b.mass * w.cross(w.cross(com));
  out.udot = out.minv * F;
  const double q0 = y[c.q], q1 = y[c.q + 1], q2 = y[c.q + 2], q3 = y[c.q + 3];
  out.qdot[0] = 0.5 * (-q1 * w.x() - q2 * w.y() - q3 * w.z());
  out.qdot[1] = 0.5 * (q0 * w.x() + q3 * w.y() - q2 * w.z());
  out.qdot[2] = 0.5 * (-q3 * w.x() + q0 * w.y() + q1 * w.z());
  out.qdot[3] = 0.5 * (q2 * w.x() - q1 * w.y() + q0 * w.z());
  out.qdot.tail<3>() = v;
  return out;
}

}  // namespace dismantle
