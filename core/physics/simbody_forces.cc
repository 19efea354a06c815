// Compiled as C++17 and without NDEBUG, like every Simbody file (see CMakeLists.txt).
#include "core/physics/simbody_forces.h"

namespace dismantle {

using Eigen::Matrix3d;
using Eigen::Vector3d;

ContactForce::ContactForce(const SimTK::SimbodyMatterSubsystem& matter,
                           const std::vector<BodyModel>& bodies, const Mobods& mobods,
                           ContactParams params, const Watchdog* watchdog)
    : matter_(matter),
      bodies_(bodies),
      mobods_(mobods),
      poses_(GivenPoses(bodies)),
      model_(params),
      watchdog_(watchdog) {}

void ContactForce::calcForce(const SimTK::State& state,
                             SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                             SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector&) const {
  if ((++evaluations_ % kPollEvery) == 0) watchdog_->Check();
  const size_t n = bodies_.size();
  for (size_t k = 0; k < n; ++k) {
    if (bodies_[k].fixed) continue;
    const SimTK::MobilizedBody& mb = matter_.getMobilizedBody(mobods_[k]);
    const SimTK::Transform& X = mb.getBodyTransform(state);
    const SimTK::SpatialVec& V = mb.getBodyVelocity(state);
    poses_[k].w = ToEigen(V[0]);
    poses_[k].v = ToEigen(V[1]);
    // A finite-difference step moves few coordinates: most bodies keep their pose.
    MoveBody(bodies_[k], ToEigen(X.R()), ToEigen(X.p()), &poses_[k]);
  }
  auto add = [this, &body_forces](size_t k, const Vector3d& torque, const Vector3d& force) {
    SimTK::SpatialVec& F = body_forces[mobods_[k]];
    F[0] += ToSimTK(torque);
    F[1] += ToSimTK(force);
  };
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i + 1; j < n; ++j) {
      if (bodies_[i].fixed && bodies_[j].fixed) continue;
      const std::vector<ContactPoint>& points = model_.Points(bodies_, poses_, i, j);
      if (!points.empty()) model_.Apply(bodies_, poses_, i, j, points, add);
    }
    if (model_.params().ground && !bodies_[i].fixed) {
      const std::vector<ContactPoint>& points = model_.Points(bodies_, poses_, i, i);
      if (!points.empty()) model_.Apply(bodies_, poses_, i, i, points, add);
    }
  }
}

void SettleDamper::calcForce(const SimTK::State& state,
                             SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                             SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector&) const {
  for (size_t k = 0; k < bodies_.size(); ++k) {
    const BodyModel& b = bodies_[k];
    if (b.fixed) continue;
    const SimTK::MobilizedBody& mb = matter_.getMobilizedBody(mobods_[k]);
    const SimTK::Vec3 w = mb.getBodyAngularVelocity(state);
    const SimTK::Vec3 p_com = mb.getBodyRotation(state) * ToSimTK(b.p_BoBcm);
    const SimTK::Vec3 v_com = mb.getBodyOriginVelocity(state) + w % p_com;
    const SimTK::Vec3 f = -linear_ * b.mass * v_com;
    const SimTK::Inertia I_G =
        mb.getBodyMassProperties(state).calcInertia().reexpress(~mb.getBodyRotation(state));
    const SimTK::Vec3 torque = -angular_ * (I_G * w);
    body_forces[mobods_[k]][0] += torque + p_com % f;
    body_forces[mobods_[k]][1] += f;
  }
}

}  // namespace dismantle
