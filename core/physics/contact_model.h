#pragma once
// The compliant contact force between the bodies of a check and the ground: Hunt-Crossley
// normal force at every manifold point, weighted by the point's share of the contact polygon,
// and regularised Coulomb friction. Pure Eigen (no Simbody): the Simbody force and the Newton
// matrix model both evaluate it, each on its own poses and with its own cache.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "core/geometry/polytope_contact.h"
#include "core/physics/body_model.h"

namespace dismantle {

struct ContactParams {
  double hunt_crossley = 100.0;       ///< dissipation c, s/m
  double transition_velocity = 1e-4;  ///< friction regularisation, m/s
  double tolerance = 0.0;             ///< penetration ignored, m
  double reference_length = 0.1;      ///< normalises contact weights, m
  double edge_slop = 1e-4;            ///< an edge axis must beat a face axis by this, m
  bool ground = true;
  double ground_height = 0.0;
  double ground_friction = 0.6;
};

/// Manifold slops are this fraction of the scene's reference length.
constexpr double kEdgeSlopFraction = 1e-3;

/// The contact parameters of a check: the options' dissipation, friction regularisation and
/// penetration tolerance, the scene's ground, and slops from `reference_length`.
ContactParams MakeContactParams(const Scene& scene, const StabilityOptions& options,
                                double reference_length);

class ContactModel {
 public:
  explicit ContactModel(ContactParams params)
      : params_(params), hunt_crossley_(params.hunt_crossley) {}

  /// Contact dissipation from now on (the settle uses its own).
  void SetHuntCrossley(double c) { hunt_crossley_ = c; }
  double hunt_crossley() const { return hunt_crossley_; }
  const ContactParams& params() const { return params_; }

  /// The contact points of bodies i < j, or of body i and the ground when j == i. Contact
  /// geometry depends on the poses only, so a pair whose two poses are bitwise those of its
  /// last evaluation reuses its points (the result is identical).
  const std::vector<ContactPoint>& Points(const std::vector<BodyModel>& bodies,
                                          const std::vector<BodyPose>& poses, size_t i, size_t j);

  /// The same points, computed afresh into `out`; the cache is left as it is (its separating
  /// axes are tried first).
  void ComputePoints(const std::vector<BodyModel>& bodies, const std::vector<BodyPose>& poses,
                     size_t i, size_t j, std::vector<ContactPoint>* out);

  /// Calls add(body index, torque about its origin, force) for the forces of `points` on
  /// bodies i and j (j == i: body i on the ground); fixed bodies get none.
  template <class Sink>
  void Apply(const std::vector<BodyModel>& bodies, const std::vector<BodyPose>& poses, size_t i,
             size_t j, const std::vector<ContactPoint>& points, Sink&& add) const {
    const BodyModel& a = bodies[i];
    Eigen::Vector3d f;
    if (i == j) {
      const double mu = std::sqrt(a.friction * params_.ground_friction);
      if (a.fixed) return;
      for (const ContactPoint& c : points) {
        if (!PointForce(c, a.stiffness, mu, nullptr, &poses[i], &f)) continue;
        add(i, Eigen::Vector3d((c.point - poses[i].p).cross(f)), f);
      }
      return;
    }
    const BodyModel& b = bodies[j];
    const double k = std::max(a.stiffness, b.stiffness);
    const double mu = std::sqrt(a.friction * b.friction);
    const BodyPose* pa = a.fixed ? nullptr : &poses[i];
    const BodyPose* pb = b.fixed ? nullptr : &poses[j];
    for (const ContactPoint& c : points) {
      if (!PointForce(c, k, mu, pa, pb, &f)) continue;
      if (pb != nullptr) add(j, Eigen::Vector3d((c.point - pb->p).cross(f)), f);
      if (pa != nullptr) add(i, Eigen::Vector3d(-(c.point - pa->p).cross(f)), Eigen::Vector3d(-f));
    }
  }

  /// The force *f on B from A at one point, A and B moving with their poses (null: at rest,
  /// the ground or a fixed body): Hunt-Crossley normal force k load (1 - c vn) and
  /// Coulomb friction regularised by the transition velocity. False when the point does not
  /// press.
  bool PointForce(const ContactPoint& c, double k, double mu, const BodyPose* a, const BodyPose* b,
                  Eigen::Vector3d* f) const {
    Eigen::Vector3d v_b = Eigen::Vector3d::Zero();
    if (b != nullptr) v_b = b->v + b->w.cross(c.point - b->p);
    Eigen::Vector3d v_a = Eigen::Vector3d::Zero();
    if (a != nullptr) v_a = a->v + a->w.cross(c.point - a->p);
    const Eigen::Vector3d v_rel = v_b - v_a;
    const double vn = v_rel.dot(c.normal);
    if (c.load <= 0.0) return false;
    // The penetration rate is -vn.
    const double fn = k * c.load * std::max(0.0, 1.0 - hunt_crossley_ * vn);
    if (fn <= 0.0) return false;
    const Eigen::Vector3d vt = v_rel - vn * c.normal;
    const double vt2 = vt.squaredNorm();
    const double vtr = params_.transition_velocity;
    *f = fn * c.normal - (mu * fn / std::sqrt(vt2 + vtr * vtr)) * vt;
    return true;
  }

 private:
  // The contact points of one body pair, and the poses they were computed at.
  struct PairCache {
    bool valid = false;
    Eigen::Matrix3d Ra = Eigen::Matrix3d::Zero(), Rb = Eigen::Matrix3d::Zero();
    Eigen::Vector3d pa = Eigen::Vector3d::Zero(), pb = Eigen::Vector3d::Zero();
    std::vector<ContactPoint> points;
    std::vector<SatHint> hints;  // per piece pair
  };

  bool Reaches(const std::vector<BodyModel>& bodies, const std::vector<BodyPose>& poses, size_t i,
               size_t j) const;
  void Compute(const std::vector<BodyModel>& bodies, const std::vector<BodyPose>& poses, size_t i,
               size_t j, std::vector<ContactPoint>* points, std::vector<SatHint>* hints) const;
  void Collide(const BodyModel& ma, const BodyPose& a, const BodyModel& mb, const BodyPose& b,
               std::vector<ContactPoint>* points, std::vector<SatHint>* hints) const;

  ContactParams params_;
  double hunt_crossley_;
  std::vector<PairCache> pairs_;  // pair (i, j), i < j, at i * n + j; ground at i * n + i
  std::vector<SatHint> scratch_hints_;
};

}  // namespace dismantle
