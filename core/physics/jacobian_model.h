#pragma once
// The free bodies' equations of motion written out, to difference them for the Newton matrix
// instead of realizing the Simbody system once per column. Every free body is a Simbody Free
// mobilizer on ground: q = (quaternion, unnormalized, then origin position), u = (angular
// velocity, origin velocity), all in ground, and its equations are Newton-Euler's about its
// origin. The forces are those of the Simbody system: gravity, the contact model and, while
// settling, the damper. Moving one coordinate recomputes only the moved body and its pairs.
// Pure (Eigen and the contact model); the integrator checks the model's value at the base point
// against Simbody's and differences Simbody instead when they disagree.

#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "core/physics/body_model.h"
#include "core/physics/contact_model.h"
#include "core/physics/newton_matrix.h"
#include "core/physics/watchdog.h"

namespace dismantle {

/// The settle damper's rates (SettleDamper): linear x mass, angular x inertia, 1/s.
struct DamperRates {
  double linear = 0.0;
  double angular = 0.0;
};

class JacobianModel {
 public:
  /// `live` is the Simbody force's contact model, whose current dissipation this one follows.
  JacobianModel(const std::vector<BodyModel>& bodies, const std::vector<BodyColumns>& columns,
                const ContactModel& live, const Eigen::Vector3d& gravity, DamperRates damper);

  /// The settle damper is on or off in the Simbody system.
  void SetSettling(bool on) { settling_ = on; }

  /// Moves the model to state y and evaluates it there; false when it does not reproduce
  /// Simbody's ydot = fy (to a millionth of its largest entry, at least gravity's), or when a
  /// body is not a quaternion Free mobilizer.
  bool SetBase(const double* y, const double* fy);

  /// The touching free bodies at the base point.
  std::vector<std::vector<bool>> Touching(double margin) const;

  /// Every column j: moves coordinate j by inc[j] and sets the rows of the moved body and of
  /// the free bodies it touches to the difference quotient. Bodies are moved one at a time (a
  /// move costs only the moved body's pairs, so grouping columns would save nothing).
  /// `watchdog` is polled per body (it throws Abort).
  void Fill(double* y, const std::vector<double>& inc, NewtonMatrix* matrix,
            const Watchdog& watchdog);

  /// The model's ydot at the base point, in state order (for tests).
  std::vector<double> BaseDerivative(int n) const;

 private:
  using Vector6d = Eigen::Matrix<double, 6, 1>;  // (angular, linear) or (torque, force)
  using Matrix6d = Eigen::Matrix<double, 6, 6>;

  struct PairWrench {
    bool touching = false;
    Vector6d on_i = Vector6d::Zero();
    Vector6d on_j = Vector6d::Zero();
  };
  // A free body's derivatives, and its inverse spatial inertia.
  struct Derivative {
    Eigen::Matrix<double, 7, 1> qdot;
    Vector6d udot;
    Matrix6d minv;
  };

  void FillColumn(size_t f, int local, double* y, const std::vector<double>& inc,
                  NewtonMatrix* matrix);
  size_t FreeOrdinal(size_t body) const;
  void SetBody(size_t f, const double* y);
  void PairForces(size_t i, size_t j, const std::vector<ContactPoint>& points, PairWrench* w);
  Derivative Evaluate(size_t body, const Vector6d& contact, const double* y,
                      const BodyColumns& c) const;

  const std::vector<BodyModel>& bodies_;
  std::vector<BodyPose> poses_;  // this model's own poses
  std::vector<BodyColumns> columns_;
  const ContactModel& live_;
  ContactModel contact_;  // this model's own contact cache
  Eigen::Vector3d gravity_;
  DamperRates damper_;
  bool settling_ = true;
  std::vector<size_t> free_;              // body indices of the free bodies, ascending
  std::vector<PairWrench> base_pairs_;    // pair (i, j), i <= j, at i * n + j
  std::vector<Vector6d> contact_wrench_;  // per body, at the base point
  std::vector<Derivative> own_;           // per free body, at the base point
  std::vector<Vector6d> delta_;           // per body, scratch
  std::vector<size_t> touched_;           // scratch
  std::vector<ContactPoint> scratch_points_;
};

}  // namespace dismantle
