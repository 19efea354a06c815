#pragma once
// The forces of a check as Simbody forces: the contact model on the bodies' Simbody poses, and
// the settle damper. Includes Simbody: only for the C++17 physics library's Simbody files.

#include <Simbody.h>

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/physics/body_model.h"
#include "core/physics/contact_model.h"
#include "core/physics/watchdog.h"

namespace dismantle {

inline Eigen::Vector3d ToEigen(const SimTK::Vec3& v) {
  return Eigen::Vector3d(v[0], v[1], v[2]);
}
inline SimTK::Vec3 ToSimTK(const Eigen::Vector3d& v) {
  return SimTK::Vec3(v.x(), v.y(), v.z());
}
inline Eigen::Matrix3d ToEigen(const SimTK::Rotation& R) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      m(i, j) = R[i][j];
  }
  return m;
}

/// The Simbody mobilized body of each body of a check (invalid for fixed bodies).
using Mobods = std::vector<SimTK::MobilizedBodyIndex>;

/// The contact model as a Simbody force, on its own copy of the bodies' poses.
class ContactForce : public SimTK::Force::Custom::Implementation {
 public:
  ContactForce(const SimTK::SimbodyMatterSubsystem& matter, const std::vector<BodyModel>& bodies,
               const Mobods& mobods, ContactParams params, const Watchdog* watchdog);

  /// The caller reinitialises the integrator after a change.
  void SetHuntCrossley(double c) { model_.SetHuntCrossley(c); }
  const ContactModel& model() const { return model_; }

  void calcForce(const SimTK::State& state, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                 SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector&) const override;
  SimTK::Real calcPotentialEnergy(const SimTK::State&) const override { return 0; }

  /// The watchdog is polled every this many evaluations (a single step can stall).
  static constexpr uint64_t kPollEvery = 64;

 private:
  const SimTK::SimbodyMatterSubsystem& matter_;
  const std::vector<BodyModel>& bodies_;
  const Mobods& mobods_;
  mutable std::vector<BodyPose> poses_;
  mutable ContactModel model_;
  const Watchdog* watchdog_;
  mutable uint64_t evaluations_ = 0;
};

/// Linear and angular damping at the centre of mass, proportional to mass and inertia, used only
/// during the settle (a mass-blind damper would not damp a tonne block at all).
class SettleDamper : public SimTK::Force::Custom::Implementation {
 public:
  SettleDamper(const SimTK::SimbodyMatterSubsystem& matter, const std::vector<BodyModel>& bodies,
               const Mobods& mobods, double linear_rate, double angular_rate)
      : matter_(matter),
        bodies_(bodies),
        mobods_(mobods),
        linear_(linear_rate),
        angular_(angular_rate) {}

  void calcForce(const SimTK::State& state, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                 SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector&) const override;
  SimTK::Real calcPotentialEnergy(const SimTK::State&) const override { return 0; }

 private:
  const SimTK::SimbodyMatterSubsystem& matter_;
  const std::vector<BodyModel>& bodies_;
  const Mobods& mobods_;
  double linear_;
  double angular_;
};

}  // namespace dismantle
