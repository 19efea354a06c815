// The stability check on Simbody. This is the only translation unit that includes Simbody; it is
// compiled as C++17 and without NDEBUG (see CMakeLists.txt).
#include "core/physics/stability.h"

#include <Simbody.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "core/geometry/polytope_contact.h"

namespace dismantle {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

constexpr double kSizeScaleLength = 0.1;  // tolerances are given for 10 cm parts

Vector3d ToEigen(const SimTK::Vec3& v) {
  return Vector3d(v[0], v[1], v[2]);
}
SimTK::Vec3 ToSimTK(const Vector3d& v) {
  return SimTK::Vec3(v.x(), v.y(), v.z());
}
Matrix3d ToEigen(const SimTK::Rotation& R) {
  Matrix3d m;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      m(i, j) = R[i][j];
  }
  return m;
}

// One body taking part in a check: free (a Simbody mobilized body) or fixed (part of ground).
struct SimBody {
  int scene_index = 0;
  bool fixed = false;
  SimTK::MobilizedBodyIndex mobod;
  const BodyGeometry* geometry = nullptr;
  std::vector<std::vector<PolytopeEdge>> edges;  // per piece
  double friction = 0.6;
  double stiffness = 1e5;  // per unit weight, N/m
  double mass = 0.0;
  Vector3d p_BoBcm = Vector3d::Zero();
  Matrix3d inertia_o = Matrix3d::Identity();  // about the body origin, body frame
  double tolerance_scale = 1.0;
  Pose X_WB0;  // given pose
  // Scratch, refreshed each force evaluation.
  Matrix3d R = Matrix3d::Identity();
  Vector3d p = Vector3d::Zero();
  Vector3d w = Vector3d::Zero();
  Vector3d v = Vector3d::Zero();
  std::vector<WorldPolytope> world;
  std::vector<Vector3d> sphere_centers;
  Vector3d center = Vector3d::Zero();
};

// Thrown from inside the integrator to abandon a check; caught in CheckStability.
struct Abort {
  bool cancelled = false;
};

// Wall-time budget and cancellation, polled from the force evaluation.
class Watchdog {
 public:
  Watchdog(const CancelToken& cancel, double max_wall_s)
      : cancel_(cancel),
        deadline_(std::chrono::steady_clock::now() +
                  std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                      std::chrono::duration<double>(max_wall_s))) {}
  // Simbody may catch what is thrown from a force and rethrow its own exception, so the
  // reason is also remembered here.
  void Check() const {
    if (cancel_.cancelled()) {
      cancelled_ = true;
      throw Abort{true};
    }
    if (std::chrono::steady_clock::now() > deadline_) {
      expired_ = true;
      throw Abort{false};
    }
  }
  bool cancelled() const { return cancelled_; }
  bool expired() const { return expired_; }

 private:
  mutable bool cancelled_ = false;
  mutable bool expired_ = false;
  CancelToken cancel_;
  std::chrono::steady_clock::time_point deadline_;
};

struct ContactParams {
  double hunt_crossley = 100.0;
  double transition_velocity = 1e-4;
  double tolerance = 0.0;
  double reference_length = 0.1;
  double edge_slop = 1e-4;
  bool ground = true;
  double ground_height = 0.0;
  double ground_friction = 0.6;
};

/// Poses a body's geometry at its scratch transform.
void PoseBody(SimBody* b) {
  const std::vector<ConvexPolytope>& pieces = b->geometry->pieces;
  b->world.resize(pieces.size());
  for (size_t k = 0; k < pieces.size(); ++k) {
    PoseWorldPolytope(pieces[k], b->edges[k], b->R, b->p, &b->world[k]);
  }
  b->sphere_centers.resize(b->geometry->spheres.size());
  for (size_t k = 0; k < b->geometry->spheres.size(); ++k) {
    b->sphere_centers[k] = b->R * b->geometry->spheres[k].center + b->p;
  }
  b->center = b->R * b->geometry->center + b->p;
}

// Compliant contact between convex pieces, spheres and the ground: Hunt-Crossley normal force
// at every manifold point, weighted by the contact polygon's boundary length, and regularised
// Coulomb friction. Works on the bodies' scratch poses and velocities; shared by the Simbody
// force and the Jacobian model, each with its own cache.
class ContactModel {
 public:
  explicit ContactModel(ContactParams params)
      : params_(params), hunt_crossley_(params.hunt_crossley) {}

  /// Contact dissipation from now on (the settle uses its own).
  void SetHuntCrossley(double c) { hunt_crossley_ = c; }
  double hunt_crossley() const { return hunt_crossley_; }
  const ContactParams& params() const { return params_; }

  /// The contact points of bodies i < j, or of body i and the ground when j == i. Contact
  /// geometry depends on the poses only, so a pair whose two poses are bitwise those of its last
  /// evaluation reuses its points (the result is identical).
  const std::vector<ContactPoint>& Points(const std::vector<SimBody>& bodies, size_t i, size_t j) {
    const size_t n = bodies.size();
    if (pairs_.size() != n * n) pairs_.assign(n * n, PairCache());
    PairCache& cache = pairs_[i * n + j];  // the diagonal holds the ground pairs
    if (!cache.Matches(bodies[i], bodies[j])) {
      cache.Store(bodies[i], bodies[j]);
      Compute(bodies, i, j, &cache.points, &cache.hints);
    }
    return cache.points;
  }

  /// The same points, computed afresh into `out`; the cache is left as it is (its separating
  /// axes are tried first).
  void ComputePoints(const std::vector<SimBody>& bodies, size_t i, size_t j,
                     std::vector<ContactPoint>* out) {
    out->clear();
    const size_t n = bodies.size();
    if (i != j) {
      const SimBody& a = bodies[i];
      const SimBody& b = bodies[j];
      const double reach = a.geometry->radius + b.geometry->radius + params_.reference_length;
      if ((a.fixed && b.fixed) || (a.center - b.center).squaredNorm() > reach * reach) return;
    }
    scratch_hints_.clear();
    if (pairs_.size() == n * n) scratch_hints_ = pairs_[i * n + j].hints;
    Compute(bodies, i, j, out, &scratch_hints_);
  }

  /// Calls add(body, torque about its origin, force) for the forces of `points` on bodies i and
  /// j (j == i: body i on the ground); fixed bodies get none.
  template <class Sink>
  void Apply(std::vector<SimBody>& bodies, size_t i, size_t j,
             const std::vector<ContactPoint>& points, Sink&& add) const {
    SimBody& a = bodies[i];
    if (i == j) {
      const double mu = std::sqrt(a.friction * params_.ground_friction);
      for (const ContactPoint& c : points)
        ApplyPoint(c, a.stiffness, mu, nullptr, &a, add);
      return;
    }
    SimBody& b = bodies[j];
    const double k = std::max(a.stiffness, b.stiffness);
    const double mu = std::sqrt(a.friction * b.friction);
    for (const ContactPoint& c : points)
      ApplyPoint(c, k, mu, &a, &b, add);
  }

 private:
  // The contact points of one body pair, and the poses they were computed at.
  struct PairCache {
    bool valid = false;
    Matrix3d Ra = Matrix3d::Zero(), Rb = Matrix3d::Zero();
    Vector3d pa = Vector3d::Zero(), pb = Vector3d::Zero();
    std::vector<ContactPoint> points;
    std::vector<SatHint> hints;  // per piece pair

    bool Matches(const SimBody& a, const SimBody& b) const {
      return valid && a.R == Ra && a.p == pa && b.R == Rb && b.p == pb;
    }
    void Store(const SimBody& a, const SimBody& b) {
      valid = true;
      Ra = a.R;
      pa = a.p;
      Rb = b.R;
      pb = b.p;
      points.clear();
    }
  };

  void Compute(const std::vector<SimBody>& bodies, size_t i, size_t j,
               std::vector<ContactPoint>* points, std::vector<SatHint>* hints) const {
    const SimBody& a = bodies[i];
    if (i == j) {
      if (!params_.ground || a.fixed) return;
      for (const WorldPolytope& piece : a.world) {
        CollideGroundPolytope(params_.ground_height, piece, params_.tolerance, points);
      }
      for (size_t s = 0; s < a.sphere_centers.size(); ++s) {
        CollideGroundSphere(params_.ground_height, a.sphere_centers[s],
                            a.geometry->spheres[s].radius, params_.tolerance, points);
      }
      return;
    }
    const SimBody& b = bodies[j];
    if (a.fixed && b.fixed) return;
    const double reach = a.geometry->radius + b.geometry->radius + params_.reference_length;
    if ((a.center - b.center).squaredNorm() > reach * reach) return;
    Collide(a, b, points, hints);
  }

  void Collide(const SimBody& a, const SimBody& b, std::vector<ContactPoint>* points,
               std::vector<SatHint>* hints) const {
    const double tol = params_.tolerance;
    hints->resize(a.world.size() * b.world.size());
    for (size_t ia = 0; ia < a.world.size(); ++ia) {
      const WorldPolytope& pa = a.world[ia];
      for (size_t ib = 0; ib < b.world.size(); ++ib) {
        const WorldPolytope& pb = b.world[ib];
        const double reach = pa.radius + pb.radius;
        if ((pa.center - pb.center).squaredNorm() > reach * reach) continue;
        CollidePolytopes(pa, pb, tol, params_.reference_length, params_.edge_slop, points,
                         &(*hints)[ia * b.world.size() + ib]);
      }
      for (size_t s = 0; s < b.sphere_centers.size(); ++s) {
        CollidePolytopeSphere(pa, b.sphere_centers[s], b.geometry->spheres[s].radius, tol, points);
      }
    }
    for (size_t s = 0; s < a.sphere_centers.size(); ++s) {
      const size_t first = points->size();
      for (const WorldPolytope& pb : b.world) {
        CollidePolytopeSphere(pb, a.sphere_centers[s], a.geometry->spheres[s].radius, tol, points);
      }
      // Those points have the polytope (B) first: flip them to run from A to B.
      for (size_t k = first; k < points->size(); ++k)
        (*points)[k].normal = -(*points)[k].normal;
      for (size_t t = 0; t < b.sphere_centers.size(); ++t) {
        CollideSpheres(a.sphere_centers[s], a.geometry->spheres[s].radius, b.sphere_centers[t],
                       b.geometry->spheres[t].radius, tol, points);
      }
    }
  }

  // Force of A on B at one point (A may be null: the ground); B gets +F, A gets -F.
  template <class Sink>
  void ApplyPoint(const ContactPoint& c, double k, double mu, SimBody* a, SimBody* b,
                  Sink& add) const {
    Vector3d v_b = Vector3d::Zero();
    if (!b->fixed) v_b = b->v + b->w.cross(c.point - b->p);
    Vector3d v_a = Vector3d::Zero();
    if (a != nullptr && !a->fixed) v_a = a->v + a->w.cross(c.point - a->p);
    const Vector3d v_rel = v_b - v_a;
    const double vn = v_rel.dot(c.normal);
    const double depth = c.depth - params_.tolerance;
    if (depth <= 0.0) return;
    // Hunt-Crossley: the penetration rate is -vn.
    const double fn = k * c.weight * depth * std::max(0.0, 1.0 - hunt_crossley_ * vn);
    if (fn <= 0.0) return;
    const Vector3d vt = v_rel - vn * c.normal;
    const double vt2 = vt.squaredNorm();
    const double vtr = params_.transition_velocity;
    const Vector3d f = fn * c.normal - (mu * fn / std::sqrt(vt2 + vtr * vtr)) * vt;
    if (!b->fixed) add(b, Vector3d((c.point - b->p).cross(f)), f);
    if (a != nullptr && !a->fixed) add(a, Vector3d(-(c.point - a->p).cross(f)), Vector3d(-f));
  }

  ContactParams params_;
  double hunt_crossley_;
  std::vector<PairCache> pairs_;  // pair (i, j), i < j, at i * n + j; ground at i * n + i
  std::vector<SatHint> scratch_hints_;
};

// The contact model as a Simbody force.
class ContactForce : public SimTK::Force::Custom::Implementation {
 public:
  ContactForce(const SimTK::SimbodyMatterSubsystem& matter, std::vector<SimBody>* bodies,
               ContactParams params, const Watchdog* watchdog)
      : matter_(matter), bodies_(bodies), model_(params), watchdog_(watchdog) {}

  /// The caller reinitialises the integrator after a change.
  void SetHuntCrossley(double c) { model_.SetHuntCrossley(c); }
  const ContactModel& model() const { return model_; }

  void calcForce(const SimTK::State& state, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                 SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector&) const override {
    // A single integrator step can stall; the budget and the cancel token are checked here too.
    if ((++evaluations_ & 63) == 0) watchdog_->Check();
    std::vector<SimBody>& bodies = *bodies_;
    const size_t n = bodies.size();
    for (SimBody& b : bodies) {
      if (!b.fixed) {
        const SimTK::MobilizedBody& mb = matter_.getMobilizedBody(b.mobod);
        const SimTK::Transform& X = mb.getBodyTransform(state);
        const SimTK::SpatialVec& V = mb.getBodyVelocity(state);
        const Matrix3d R = ToEigen(X.R());
        const Vector3d p = ToEigen(X.p());
        b.w = ToEigen(V[0]);
        b.v = ToEigen(V[1]);
        // A finite-difference step moves few coordinates: most bodies keep their pose.
        if (R != b.R || p != b.p) {
          b.R = R;
          b.p = p;
          PoseBody(&b);
        }
      }
    }
    auto add = [&body_forces](const SimBody* b, const Vector3d& torque, const Vector3d& force) {
      SimTK::SpatialVec& F = body_forces[b->mobod];
      F[0] += ToSimTK(torque);
      F[1] += ToSimTK(force);
    };
    for (size_t i = 0; i < n; ++i) {
      for (size_t j = i + 1; j < n; ++j) {
        if (bodies[i].fixed && bodies[j].fixed) continue;
        const std::vector<ContactPoint>& points = model_.Points(bodies, i, j);
        if (!points.empty()) model_.Apply(bodies, i, j, points, add);
      }
      if (model_.params().ground && !bodies[i].fixed) {
        const std::vector<ContactPoint>& points = model_.Points(bodies, i, i);
        if (!points.empty()) model_.Apply(bodies, i, i, points, add);
      }
    }
  }

  SimTK::Real calcPotentialEnergy(const SimTK::State&) const override { return 0; }

 private:
  const SimTK::SimbodyMatterSubsystem& matter_;
  std::vector<SimBody>* bodies_;
  mutable ContactModel model_;
  const Watchdog* watchdog_;
  mutable uint64_t evaluations_ = 0;
};
// Linear and angular damping at the centre of mass, proportional to mass and inertia, used only
// during the settle (a mass-blind damper would not damp a tonne block at all).
class SettleDamper : public SimTK::Force::Custom::Implementation {
 public:
  SettleDamper(const SimTK::SimbodyMatterSubsystem& matter, const std::vector<SimBody>* bodies,
               double linear_rate, double angular_rate)
      : matter_(matter), bodies_(bodies), linear_(linear_rate), angular_(angular_rate) {}

  void calcForce(const SimTK::State& state, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                 SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector&) const override {
    for (const SimBody& b : *bodies_) {
      if (b.fixed) continue;
      const SimTK::MobilizedBody& mb = matter_.getMobilizedBody(b.mobod);
      const SimTK::Vec3 w = mb.getBodyAngularVelocity(state);
      const SimTK::Vec3 p_com = mb.getBodyRotation(state) * ToSimTK(b.p_BoBcm);
      const SimTK::Vec3 v_com = mb.getBodyOriginVelocity(state) + w % p_com;
      const SimTK::Vec3 f = -linear_ * b.mass * v_com;
      const SimTK::Inertia I_G =
          mb.getBodyMassProperties(state).calcInertia().reexpress(~mb.getBodyRotation(state));
      const SimTK::Vec3 torque = -angular_ * (I_G * w);
      body_forces[b.mobod][0] += torque + p_com % f;
      body_forces[b.mobod][1] += f;
    }
  }
  SimTK::Real calcPotentialEnergy(const SimTK::State&) const override { return 0; }

 private:
  const SimTK::SimbodyMatterSubsystem& matter_;
  const std::vector<SimBody>* bodies_;
  double linear_;
  double angular_;
};

// World bounding box of a body's posed geometry.
std::pair<Vector3d, Vector3d> WorldBox(const SimBody& b) {
  Vector3d lo = Vector3d::Constant(1e300), hi = -lo;
  for (const WorldPolytope& w : b.world) {
    lo = lo.cwiseMin(w.lo);
    hi = hi.cwiseMax(w.hi);
  }
  for (size_t k = 0; k < b.sphere_centers.size(); ++k) {
    const Vector3d r = Vector3d::Constant(b.geometry->spheres[k].radius);
    lo = lo.cwiseMin(b.sphere_centers[k] - r);
    hi = hi.cwiseMax(b.sphere_centers[k] + r);
  }
  return {lo, hi};
}

// Short number formatting for verdict reasons ("5.2 mm", "0.517 rad/s").
std::string Num(double x) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.3g", x);
  return buffer;
}

double RotationAngle(const Eigen::Quaterniond& q0, const Matrix3d& R) {
  const Matrix3d D = q0.toRotationMatrix().transpose() * R;
  const double c = std::clamp((D.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c);
}

// Median body size, the length that normalises contact weights and slops.
double ReferenceLength(const SceneGeometry& geometry) {
  std::vector<double> sizes;
  for (const BodyGeometry& g : geometry.bodies)
    sizes.push_back(g.size);
  if (sizes.empty()) return kSizeScaleLength;
  std::sort(sizes.begin(), sizes.end());
  return std::max(sizes[sizes.size() / 2], 1e-4);
}

// Which free bodies touch (world boxes within `margin`), as a symmetric adjacency over the free
// bodies in order.
std::vector<std::vector<bool>> TouchingFree(const std::vector<SimBody>& bodies, double margin) {
  std::vector<std::pair<Vector3d, Vector3d>> boxes;
  for (const SimBody& b : bodies) {
    if (!b.fixed) boxes.push_back(WorldBox(b));
  }
  const size_t n = boxes.size();
  std::vector<std::vector<bool>> touching(n, std::vector<bool>(n, false));
  for (size_t i = 0; i < n; ++i) {
    touching[i][i] = true;
    for (size_t j = i + 1; j < n; ++j) {
      const bool apart = ((boxes[i].first - boxes[j].second).array() > margin).any() ||
                         ((boxes[j].first - boxes[i].second).array() > margin).any();
      touching[i][j] = touching[j][i] = !apart;
    }
  }
  return touching;
}

using Vector6d = Eigen::Matrix<double, 6, 1>;  // (angular, linear), or (torque, force)
using Matrix6d = Eigen::Matrix<double, 6, 6>;

Matrix3d Cross(const Vector3d& c) {
  Matrix3d m;
  m << 0, -c.z(), c.y(), c.z(), 0, -c.x(), -c.y(), c.x(), 0;
  return m;
}

// Where a free body's coordinates sit in the state vector y = (q, u).
struct Columns {
  int q, nq, u, nu;
};

// The right-hand side of the ODE for the free bodies, written out instead of realized through
// Simbody, to difference it for the Newton matrix. Every free body is a Simbody Free mobilizer
// on ground: q = (quaternion, unnormalized, then origin position), u = (angular velocity,
// origin velocity), all in ground, and its equations are Newton-Euler's about its origin.
// The forces are those of the Simbody system: gravity, the contact model and, while settling,
// the damper. A finite difference then recomputes only the moved bodies and the pairs they
// belong to. The model's value at the Jacobian's point is compared with Simbody's, and the
// caller falls back to differencing Simbody when they disagree.
class JacobianModel {
 public:
  JacobianModel(const std::vector<SimBody>& bodies, const std::vector<Columns>& columns,
                const ContactModel& live, const Vector3d& gravity, double settle_linear,
                double settle_angular)
      : bodies_(bodies),
        columns_(columns),
        live_(live),
        contact_(live.params()),
        gravity_(gravity),
        settle_linear_(settle_linear),
        settle_angular_(settle_angular) {
    for (size_t i = 0; i < bodies_.size(); ++i) {
      if (!bodies_[i].fixed) free_.push_back(i);
    }
    const size_t n = bodies_.size();
    base_pairs_.assign(n * n, PairWrench());
    contact_wrench_.assign(n, Vector6d::Zero());
    delta_.assign(n, Vector6d::Zero());
    own_.resize(free_.size());
  }

  /// The settle damper is on or off in the Simbody system.
  void SetSettling(bool on) { settling_ = on; }

  /// Moves the model to y and evaluates it there; false when it does not reproduce Simbody's
  /// ydot = fy (to a millionth of its largest entry), or when a body is not a quaternion Free
  /// mobilizer.
  bool SetBase(const SimTK::Vector& y, const SimTK::Vector& fy) {
    contact_.SetHuntCrossley(live_.hunt_crossley());
    for (const Columns& c : columns_) {
      if (c.nq != 7 || c.nu != 6) return false;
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
        const std::vector<ContactPoint>& points = contact_.Points(bodies_, i, j);
        w.touching = !points.empty();
        if (!w.touching) continue;
        PairForces(i, j, points, &w);
        contact_wrench_[i] += w.on_i;
        if (i != j) contact_wrench_[j] += w.on_j;
      }
    }
    double scale = 0.0, error = 0.0;
    for (size_t f = 0; f < free_.size(); ++f) {
      own_[f] = Evaluate(bodies_[free_[f]], contact_wrench_[free_[f]], y, columns_[f]);
      const Columns& c = columns_[f];
      for (int k = 0; k < 7; ++k) {
        scale = std::max(scale, std::abs(fy[c.q + k]));
        error = std::max(error, std::abs(fy[c.q + k] - own_[f].qdot[k]));
      }
      for (int k = 0; k < 6; ++k) {
        scale = std::max(scale, std::abs(fy[c.u + k]));
        error = std::max(error, std::abs(fy[c.u + k] - own_[f].udot[k]));
      }
    }
    // The accelerations are sums of forces as large as the weights they balance: compare at
    // gravity's scale at least.
    return error <= 1e-6 * std::max(scale, gravity_.norm()) + 1e-12;
  }

  /// The touching free bodies at the base point.
  std::vector<std::vector<bool>> Touching(double margin) const {
    return TouchingFree(bodies_, margin);
  }

  /// Every column: moves one coordinate of one free body by inc[j] and fills the rows of that
  /// body and of the free bodies it touches with the difference quotient, into cols[j][row].
  /// Bodies are moved one at a time (a move costs only the moved body's pairs, so grouping
  /// columns would save nothing). `watchdog` is polled per body.
  void Fill(SimTK::Vector& y, const std::vector<double>& inc, double* const* cols,
            const Watchdog& watchdog) {
    for (size_t f = 0; f < free_.size(); ++f) {
      watchdog.Check();
      for (int local = 0; local < 13; ++local)
        FillColumn(f, local, y, inc, cols);
    }
  }

 private:
  void FillColumn(size_t f, int local, SimTK::Vector& y, const std::vector<double>& inc,
                  double* const* cols) {
    const size_t n = bodies_.size();
    const bool position = local < 7;
    {
      const Columns& c = columns_[f];
      const int j = position ? c.q + local : c.u + (local - 7);
      const size_t m = free_[f];
      SimBody& b = bodies_[m];
      const Motion saved_pose{b.R, b.p, b.w, b.v};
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
          contact_.ComputePoints(bodies_, i, k, &scratch_points_);
          points = &scratch_points_;
        } else {
          if (!base.touching) continue;
          points = &contact_.Points(bodies_, i, k);  // the pose is the base's: cached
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
          delta_[x] = now_x - base_x;  // one moved body per partner (the colouring)
          touched_.push_back(x);
        }
      }
      const double inv = 1.0 / inc[j];
      double* col = cols[j];
      const Own moved_own = Evaluate(b, contact_wrench_[m] + delta_[m], y, c);
      for (int k = 0; k < 7; ++k)
        col[c.q + k] = (moved_own.qdot[k] - own_[f].qdot[k]) * inv;
      for (int k = 0; k < 6; ++k)
        col[c.u + k] = (moved_own.udot[k] - own_[f].udot[k]) * inv;
      for (size_t x : touched_) {
        const size_t fx = FreeOrdinal(x);
        const Vector6d du = own_[fx].minv * delta_[x];
        const Columns& cx = columns_[fx];
        for (int k = 0; k < 6; ++k)
          col[cx.u + k] = du[k] * inv;
      }
      y[j] = saved;
      Restore(saved_pose, &b);
    }
  }

  struct PairWrench {
    bool touching = false;
    Vector6d on_i = Vector6d::Zero();
    Vector6d on_j = Vector6d::Zero();
  };
  // A free body's derivatives, and its inverse spatial inertia.
  struct Own {
    Eigen::Matrix<double, 7, 1> qdot;
    Vector6d udot;
    Matrix6d minv;
  };

  size_t FreeOrdinal(size_t body) const {
    return static_cast<size_t>(std::lower_bound(free_.begin(), free_.end(), body) - free_.begin());
  }

  // Scratch pose and velocity of free body f from y, re-posing its geometry if it moved.
  void SetBody(size_t f, const SimTK::Vector& y) {
    const Columns& c = columns_[f];
    SimBody& b = bodies_[free_[f]];
    Eigen::Quaterniond q(y[c.q], y[c.q + 1], y[c.q + 2], y[c.q + 3]);
    q.normalize();
    const Matrix3d R = q.toRotationMatrix();
    const Vector3d p(y[c.q + 4], y[c.q + 5], y[c.q + 6]);
    b.w = Vector3d(y[c.u], y[c.u + 1], y[c.u + 2]);
    b.v = Vector3d(y[c.u + 3], y[c.u + 4], y[c.u + 5]);
    if (R != b.R || p != b.p) {
      b.R = R;
      b.p = p;
      PoseBody(&b);
    }
  }

  // A body's scratch pose and velocity.
  struct Motion {
    Matrix3d R;
    Vector3d p, w, v;
  };
  static void Restore(const Motion& s, SimBody* b) {
    b->w = s.w;
    b->v = s.v;
    if (s.R != b->R || s.p != b->p) {
      b->R = s.R;
      b->p = s.p;
      PoseBody(b);
    }
  }

  void PairForces(size_t i, size_t j, const std::vector<ContactPoint>& points, PairWrench* w) {
    SimBody* first = &bodies_[i];
    contact_.Apply(bodies_, i, j, points,
                   [first, w](const SimBody* b, const Vector3d& torque, const Vector3d& force) {
                     Vector6d& target = b == first ? w->on_i : w->on_j;
                     target.head<3>() += torque;
                     target.tail<3>() += force;
                   });
  }

  // Newton-Euler about the body origin: M (wdot, a_o) = F - gyroscopic, with
  // M = [I_o, m [c]x; -m [c]x, m 1] and c the mass centre's offset, in ground.
  Own Evaluate(const SimBody& b, const Vector6d& contact, const SimTK::Vector& y,
               const Columns& c) const {
    Own out;
    const Vector3d w = b.w, v = b.v;
    const Vector3d com = b.R * b.p_BoBcm;
    const Matrix3d I_o = b.R * b.inertia_o * b.R.transpose();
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
      const Vector3d f = -settle_linear_ * b.mass * (v + w.cross(com));
      F.head<3>() += -settle_angular_ * (I_o * w) + com.cross(f);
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

  std::vector<SimBody> bodies_;  // a copy: its own scratch poses
  std::vector<Columns> columns_;
  const ContactModel& live_;  // the Simbody force's model (its current dissipation)
  ContactModel contact_;      // this model's own contact cache
  Vector3d gravity_;
  double settle_linear_, settle_angular_;
  bool settling_ = true;
  std::vector<size_t> free_;              // body indices of the free bodies, ascending
  std::vector<PairWrench> base_pairs_;    // pair (i, j), i <= j, at i * n + j
  std::vector<Vector6d> contact_wrench_;  // per body, at the base point
  std::vector<Own> own_;                  // per free body, at the base point
  std::vector<Vector6d> delta_;           // per body, scratch
  std::vector<size_t> touched_;           // scratch
  std::vector<ContactPoint> scratch_points_;
};

// Layouts of the two CPodes (SUNDIALS) C types a Jacobian function receives, as compiled into
// Simbody 3.7's SimTKmath: SUNDIALS' dense matrix, and SimTK's N_Vector, whose content holds a
// SimTK::Vector. SimTKcpodes.h passes the Jacobian function as void*, so nothing declares them.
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

// The integrator: CPodes (BDF, Newton, dense LU) driven directly instead of through
// SimTK::CPodesIntegrator, set up as that class sets it up, for one reason: the Newton matrix.
// CPodes' own finite-difference Jacobian moves one of the 13 coordinates of one body per force
// evaluation. A body's coordinates act only on its own rows and on those of the bodies it
// touches, so the columns of bodies more than two contacts apart are moved together (a
// distance-2 colouring of the contact graph), and each column keeps only its body's rows and
// its neighbours' rows. Same increments as CPodes; far fewer evaluations.
class BodyIntegrator final : public SimTK::CPodesSystem {
 public:
  BodyIntegrator(const SimTK::MultibodySystem& system, const SimTK::SimbodyMatterSubsystem& matter,
                 const std::vector<SimBody>* bodies, const Watchdog* watchdog, double accuracy,
                 int max_order, int64_t max_steps, double touch_margin, double transition_velocity)
      : system_(system),
        matter_(matter),
        bodies_(bodies),
        watchdog_(watchdog),
        rel_tol_(accuracy),
        abs_tol_(0.1 * accuracy),
        touch_margin_(touch_margin),
        transition_velocity_(transition_velocity),
        cpodes_(SimTK::CPodes::ExplicitODE, SimTK::CPodes::BDF, SimTK::CPodes::Newton) {
    cpodes_.setMaxOrd(max_order);
    max_steps_ = static_cast<int>(std::min<int64_t>(max_steps, 1 << 30));
  }

  /// Starts from `state` (realized to Velocity at least).
  void Initialize(const SimTK::State& state) {
    state_ = state;
    report_ = state;
    const int ny = state_.getNY();
    for (const SimBody& b : *bodies_) {
      if (b.fixed) continue;
      const SimTK::MobilizedBody& mb = matter_.getMobilizedBody(b.mobod);
      const Columns c{mb.getFirstQIndex(state_), mb.getNumQ(state_),
                      state_.getNQ() + mb.getFirstUIndex(state_), mb.getNumU(state_)};
      columns_.push_back(c);
      position_scale_.push_back(b.geometry->radius);
      // The smallest increments that still resolve a change: CPodes' own minimum shrinks with
      // the step and vanishes for coordinates that are zero (a quaternion component, a body at
      // x = 0, a body at rest), and a change below the rounding of the contact geometry or of
      // the summed forces differences noise. Rotations of 1e-8 rad and translations of 1e-8
      // body sizes keep eight digits of the vertices; velocity changes of a thousandth of the
      // friction's transition speed keep the friction linear and well above the rounding.
      inc_floor_.resize(ny, 0.0);
      const double size = std::max(b.geometry->radius, 1e-4);
      const double srur = std::sqrt(std::numeric_limits<double>::epsilon());
      if (c.nq == 7 && c.nu == 6) {
        for (int k = 0; k < 4; ++k)
          inc_floor_[c.q + k] = srur;
        for (int k = 4; k < 7; ++k)
          inc_floor_[c.q + k] = srur * size;
        for (int k = 0; k < 3; ++k) {
          inc_floor_[c.u + k] = 1e-3 * transition_velocity_ / size;
          inc_floor_[c.u + 3 + k] = 1e-3 * transition_velocity_;
        }
      }
    }
    system_.realize(state_, SimTK::Stage::Acceleration);
    Check(cpodes_.init(*this, state_.getTime(), state_.getY(), state_.getYDot(),
                       SimTK::CPodes::WeightFunction, rel_tol_, &abs_tol_),
          "init");
    Check(cpodes_.lapackDense(ny), "lapackDense");
    Check(cpodes_.setNonlinConvCoef(0.01), "setNonlinConvCoef");
    Check(cpodes_.projDefine(), "projDefine");
    Check(cpodes_.setMaxNumSteps(max_steps_), "setMaxNumSteps");
    Check(cpodes_.dlsSetJacFn(reinterpret_cast<void*>(&BodyIntegrator::Jacobian), this),
          "dlsSetJacFn");
    Check(cpodes_.setEwtFn(), "setEwtFn");
    y_.resize(ny);
    yp_.resize(ny);
    y_ = state_.getY();
    time_ = state_.getTime();
    Report();
  }

  /// The state at the last reported time (its discrete variables those of the integration);
  /// change it, then call Restart(). Not the state at the end of the last internal step: at
  /// rest CPodes steps far past the reported time (even past the end of the check), and a
  /// restart from there would skip that stretch with an extrapolated state.
  SimTK::State& ReportedState() {
    state_.updTime() = time_;
    state_.updY() = report_.getY();
    return state_;
  }

  /// Restarts the integration from the (modified) reported state.
  void Restart() {
    steps_before_ = steps();
    factorizations_before_ = factorizations();
    system_.realize(state_, SimTK::Stage::Acceleration);
    Check(cpodes_.reInit(*this, state_.getTime(), state_.getY(), state_.getYDot(),
                         SimTK::CPodes::WeightFunction, rel_tol_, &abs_tol_),
          "reInit");
    report_ = state_;
    time_ = state_.getTime();
    y_ = state_.getY();
    Report();
  }

  /// Integrates to `t` (interpolating when the last internal step went past it).
  void StepTo(double t) {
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

  /// The state at the last reported time, realized to Velocity.
  const SimTK::State& state() const { return report_; }
  double time() const { return time_; }
  int64_t realizations() const { return realizations_; }
  int64_t jacobians() const { return jacobians_; }
  int64_t fallbacks() const { return fallbacks_; }
  /// The free bodies' coordinates, in body order (after Initialize).
  const std::vector<Columns>& columns() const { return columns_; }
  /// Builds Newton matrices from `model` from now on (null: by differencing Simbody).
  void UseModel(JacobianModel* model) { model_ = model; }
  /// Also differences Simbody at every Newton matrix and records the difference in `audit`.
  void SetAudit(JacobianAudit* audit) { audit_ = audit; }
  int64_t jacobian_realizations() const { return jacobian_realizations_; }
  /// LU factorizations and steps since Initialize (CPodes' own counters restart at reInit).
  int64_t factorizations() {
    int n = 0;
    cpodes_.getNumLinSolvSetups(&n);
    return factorizations_before_ + n;
  }
  int64_t steps() {
    int n = 0;
    cpodes_.getNumSteps(&n);
    return steps_before_ + n;
  }

  // Error weights 1 / (rtol |y_i| + atol), as CPodes' own, except for positions: their
  // tolerance is relative to the body's size instead of to its distance from the origin, so that
  // a scene integrates alike wherever it sits (a body 0.5 m from the origin was allowed ten
  // times the error of one at 5 cm, and drifted).
  int weight(const SimTK::Vector& y, SimTK::Vector& weights) const override {
    weights.resize(y.size());
    for (int i = 0; i < y.size(); ++i)
      weights[i] = 1.0 / (rel_tol_ * std::abs(y[i]) + abs_tol_);
    for (size_t f = 0; f < columns_.size(); ++f) {
      const Columns& c = columns_[f];
      if (c.nq != 7) continue;
      for (int k = 4; k < 7; ++k)
        weights[c.q + k] = 1.0 / (rel_tol_ * position_scale_[f] + abs_tol_);
    }
    return 0;
  }

  int explicitODE(SimTK::Real t, const SimTK::Vector& y, SimTK::Vector& ydot) const override {
    ++realizations_;
    try {
      state_.updTime() = t;
      state_.updY() = y;
      system_.realize(state_, SimTK::Stage::Acceleration);
    } catch (...) {
      return Failure();
    }
    ydot = state_.getYDot();
    return SimTK::CPodes::Success;
  }

  // Normalises the quaternions and removes the normal part of the error estimate, as
  // SimTK::CPodesIntegrator does after every step.
  int project(SimTK::Real t, const SimTK::Vector& y, SimTK::Vector& ycorr, SimTK::Real,
              SimTK::Vector& err) const override {
    try {
      state_.updTime() = t;
      state_.updY() = y;
      system_.realize(state_, SimTK::Stage::Position);
      const int nq = state_.getNQ();
      SimTK::Vector q_err;
      if (err.size() > 0) q_err = err(0, nq);
      SimTK::ProjectOptions options(rel_tol_);
      options.setOption(SimTK::ProjectOptions::LocalOnly);
      SimTK::ProjectResults results;
      system_.projectQ(state_, q_err, options, results);
      if (results.getExitStatus() != SimTK::ProjectResults::Succeeded) {
        return SimTK::CPodes::RecoverableError;
      }
      if (err.size() > 0) err(0, nq) = q_err;
    } catch (...) {
      return Failure();
    }
    ycorr = state_.getY() - y;
    return SimTK::CPodes::Success;
  }

 private:
  static void Check(int status, const char* what) {
    if (status != SimTK::CPodes::Success) {
      throw std::runtime_error(std::string("CPodes ") + what + " failed");
    }
  }

  // The watchdog's abort passes through Simbody as some exception: stop for good then.
  int Failure() const {
    if (watchdog_->cancelled() || watchdog_->expired()) return SimTK::CPodes::UnrecoverableError;
    return SimTK::CPodes::RecoverableError;
  }

  void Report() {
    report_.updTime() = time_;
    report_.updY() = y_;
    system_.realize(report_, SimTK::Stage::Position);
    system_.projectQ(report_, rel_tol_);
    system_.realize(report_, SimTK::Stage::Velocity);
  }

  static int Jacobian(int n, double t, void* y_vector, void* fy_vector, void* jac_matrix,
                      void* self_pointer, void* tmp1, void*, void*) {
    auto* self = static_cast<BodyIntegrator*>(self_pointer);
    auto* jac = static_cast<DlsMatLayout*>(jac_matrix);
    // The layouts above are Simbody 3.7's; a SimTKmath built otherwise fails here, loudly (the
    // check then ends with an error), instead of filling memory it does not understand.
    if (jac->m != n || jac->n != n || jac->ldim != n || jac->cols == nullptr ||
        jac->cols[0] != jac->data || VectorOf(y_vector).size() != n ||
        VectorOf(fy_vector).size() != n || VectorOf(tmp1).size() != n) {
      std::fprintf(stderr,
                   "dismantle: CPodes' Jacobian arguments do not have Simbody 3.7's layout\n");
      return SimTK::CPodes::UnrecoverableError;
    }
    return self->DoJacobian(n, t, VectorOf(y_vector), VectorOf(fy_vector), jac, VectorOf(tmp1));
  }

  int DoJacobian(int n, double t, SimTK::Vector& y, const SimTK::Vector& fy, DlsMatLayout* jac,
                 SimTK::Vector& f) {
    ++jacobians_;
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
    const double min_inc = fnorm != 0.0 ? 1000.0 * std::abs(h) * uround * n * fnorm : 1.0;
    std::vector<double> inc(n);
    for (int j = 0; j < n; ++j)
      inc[j] = std::max({srur * std::abs(y[j]), min_inc / ewt[j], inc_floor_[j]});
    for (int j = 0; j < jac->n; ++j)
      std::fill(jac->cols[j], jac->cols[j] + jac->m, 0.0);

    if (model_ != nullptr && model_->SetBase(y, fy)) {
      try {
        model_->Fill(y, inc, jac->cols, *watchdog_);
      } catch (const Abort&) {
        return SimTK::CPodes::UnrecoverableError;
      }
      if (audit_ != nullptr) {
        // Differences Simbody too, at the model's contacts, and compares column by column.
        std::vector<double> data(static_cast<size_t>(n) * n, 0.0);
        std::vector<double*> cols(n);
        for (int j = 0; j < n; ++j)
          cols[j] = data.data() + static_cast<size_t>(j) * n;
        const int64_t before = realizations_;
        const int status =
            DifferenceSimbody(t, y, fy, inc, model_->Touching(touch_margin_), cols.data(), f);
        audit_->realizations += realizations_ - before;
        if (status != SimTK::CPodes::Success) return status;
        double largest = 0.0;
        for (int j = 0; j < n; ++j) {
          for (int i = 0; i < n; ++i)
            largest = std::max(largest, std::abs(cols[j][i]));
        }
        for (int j = 0; j < n; ++j) {
          double col_max = 0.0, diff = 0.0;
          for (int i = 0; i < n; ++i) {
            col_max = std::max(col_max, std::abs(cols[j][i]));
            diff = std::max(diff, std::abs(cols[j][i] - jac->cols[j][i]));
          }
          const double e = diff / (col_max + 1e-4 * largest);
          audit_->max_error = std::max(audit_->max_error, e);
        }
        ++audit_->compared;
      }
      return SimTK::CPodes::Success;
    }
    ++fallbacks_;
    // The model's poses are y's even when its forces disagree; the Simbody force's are those of
    // its last evaluation.
    const int64_t before = realizations_;
    const int status = DifferenceSimbody(
        t, y, fy, inc,
        model_ != nullptr ? model_->Touching(touch_margin_) : TouchingFree(*bodies_, touch_margin_),
        jac->cols, f);
    jacobian_realizations_ += realizations_ - before;
    return status;
  }

  // The Newton matrix by differencing Simbody: the columns of bodies more than two contacts
  // apart are moved together (a distance-2 colouring of `touching`, greedy in body order), and
  // each column keeps only the rows of its body and of the bodies it touches.
  int DifferenceSimbody(double t, SimTK::Vector& y, const SimTK::Vector& fy,
                        const std::vector<double>& inc,
                        const std::vector<std::vector<bool>>& touching, double* const* jac_cols,
                        SimTK::Vector& f) {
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
      const Columns& c = columns_[b];
      for (int i = 0; i < c.nq; ++i)
        fn(c.q + i);
      for (int i = 0; i < c.nu; ++i)
        fn(c.u + i);
    };
    const int per_body = 13;
    std::vector<int> cols;
    std::vector<double> saved;
    std::vector<size_t> owners;
    for (int g = 0; g < colours; ++g) {
      for (int local = 0; local < per_body; ++local) {
        cols.clear();
        saved.clear();
        owners.clear();
        for (size_t b = 0; b < nb; ++b) {
          if (colour[b] != g) continue;
          const Columns& c = columns_[b];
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
          y[j] += inc[j];
        }
        if (cols.empty()) continue;
        const int status = explicitODE(t, y, f);
        for (size_t k = 0; k < cols.size(); ++k)
          y[cols[k]] = saved[k];
        if (status != SimTK::CPodes::Success) return status;
        for (size_t k = 0; k < cols.size(); ++k) {
          double* col = jac_cols[cols[k]];
          const double inv = 1.0 / inc[cols[k]];
          for (size_t r = 0; r < nb; ++r) {
            if (!touching[owners[k]][r]) continue;
            for_rows(r, [&](int i) {
              col[i] = (f[i] - fy[i]) * inv;
            });
          }
        }
      }
    }
    return SimTK::CPodes::Success;
  }

  const SimTK::MultibodySystem& system_;
  const SimTK::SimbodyMatterSubsystem& matter_;
  const std::vector<SimBody>* bodies_;
  const Watchdog* watchdog_;
  double rel_tol_;
  double abs_tol_;
  double touch_margin_;
  double transition_velocity_;
  std::vector<double> inc_floor_;       // per state entry
  std::vector<double> position_scale_;  // per free body: its size, m
  int max_steps_ = 0;
  SimTK::CPodes cpodes_;
  std::vector<Columns> columns_;  // per free body, in body order
  mutable SimTK::State state_;    // every evaluation's state
  SimTK::State report_;           // the reported state
  SimTK::Vector y_, yp_;
  double time_ = 0.0;
  mutable int64_t realizations_ = 0;
  int64_t jacobians_ = 0;
  int64_t jacobian_realizations_ = 0;
  int64_t fallbacks_ = 0;
  int64_t steps_before_ = 0;
  int64_t factorizations_before_ = 0;
  JacobianModel* model_ = nullptr;
  JacobianAudit* audit_ = nullptr;
};

// The load each body's contacts carry, estimated once per scene so that every configuration of
// the scene (and every cluster checked alone) uses the same stiffness: the weight of all bodies
// connected to it through overlapping bounding spheres.
std::vector<double> EstimateLoads(const Scene& scene, const SceneGeometry& geometry) {
  const size_t n = scene.bodies.size();
  std::vector<int> component(n);
  for (size_t i = 0; i < n; ++i)
    component[i] = static_cast<int>(i);
  auto find = [&component](int x) {
    while (component[x] != x)
      x = component[x] = component[component[x]];
    return x;
  };
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i + 1; j < n; ++j) {
      if (scene.bodies[i].fixed || scene.bodies[j].fixed) continue;
      const Vector3d ci = scene.bodies[i].X_WB * geometry.bodies[i].center;
      const Vector3d cj = scene.bodies[j].X_WB * geometry.bodies[j].center;
      const double reach = 1.05 * (geometry.bodies[i].radius + geometry.bodies[j].radius);
      if ((ci - cj).squaredNorm() <= reach * reach) {
        component[find(static_cast<int>(i))] = find(static_cast<int>(j));
      }
    }
  }
  const double g = scene.gravity.norm();
  std::vector<double> weight(n, 0.0);
  for (size_t i = 0; i < n; ++i) {
    if (!scene.bodies[i].fixed)
      weight[find(static_cast<int>(i))] += scene.bodies[i].mass_properties.mass * g;
  }
  std::vector<double> load(n);
  for (size_t i = 0; i < n; ++i) {
    load[i] = scene.bodies[i].fixed ? 0.0 : weight[find(static_cast<int>(i))];
  }
  return load;
}

// The islands of a configuration: its free bodies connected through touching ones (world boxes
// within `margin` at the given poses; fixed bodies connect nothing), as scene-index masks in
// order of their lowest body.
std::vector<uint64_t> Islands(const std::vector<SimBody>& bodies, double margin) {
  const std::vector<std::vector<bool>> touching = TouchingFree(bodies, margin);
  std::vector<const SimBody*> free;
  for (const SimBody& b : bodies) {
    if (!b.fixed) free.push_back(&b);
  }
  std::vector<bool> seen(free.size(), false);
  std::vector<uint64_t> islands;
  for (size_t f = 0; f < free.size(); ++f) {
    if (seen[f]) continue;
    uint64_t island = 0;
    std::vector<size_t> stack{f};
    seen[f] = true;
    while (!stack.empty()) {
      const size_t a = stack.back();
      stack.pop_back();
      island |= uint64_t{1} << free[a]->scene_index;
      for (size_t b = 0; b < free.size(); ++b) {
        if (touching[a][b] && !seen[b]) {
          seen[b] = true;
          stack.push_back(b);
        }
      }
    }
    islands.push_back(island);
  }
  return islands;
}

// The bodies of configuration `mask` of the scene (fixed bodies always), posed as given.
std::vector<SimBody> MakeBodies(const Scene& scene, const SceneGeometry& geometry, uint64_t mask,
                                const StabilityOptions& options);

// One integration attempt of one configuration (Algorithm 2): verdict stable or unstable, or
// undecided when the integrator fails or the attempt's budget runs out.
Result<StabilityReport> Simulate(const Scene& scene, const SceneGeometry& geometry, uint64_t mask,
                                 const StabilityOptions& options, const CancelToken& cancel,
                                 JacobianAudit* audit) {
  const auto wall_start = std::chrono::steady_clock::now();
  auto wall_seconds = [&wall_start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  };

  StabilityReport report;
  report.attempts = 1;
  std::vector<SimBody> bodies = MakeBodies(scene, geometry, mask, options);
  const double reference_length = ReferenceLength(geometry);
  bool any_free = false;
  for (const SimBody& b : bodies)
    any_free = any_free || !b.fixed;
  if (!any_free) {
    report.verdict = Verdict::kStable;
    report.stable = true;
    report.wall_time = wall_seconds();
    return report;
  }

  const Watchdog watchdog(cancel, options.max_wall_time_s);
  try {
    SimTK::MultibodySystem system;
    SimTK::SimbodyMatterSubsystem matter(system);
    SimTK::GeneralForceSubsystem forces(system);
    SimTK::Force::UniformGravity gravity(forces, matter, ToSimTK(scene.gravity));
    for (SimBody& b : bodies) {
      if (b.fixed) continue;
      const MassProperties& mp = scene.bodies[b.scene_index].mass_properties;
      const Matrix3d& I = mp.I_Bcm;
      const SimTK::Inertia I_cm(I(0, 0), I(1, 1), I(2, 2), I(0, 1), I(0, 2), I(1, 2));
      const SimTK::Vec3 com = ToSimTK(mp.p_BoBcm);
      const SimTK::Inertia I_o = I_cm.shiftFromMassCenter(-com, mp.mass);
      SimTK::Body::Rigid rigid(SimTK::MassProperties(mp.mass, com, I_o));
      SimTK::MobilizedBody::Free mobod(matter.Ground(), SimTK::Transform(), rigid,
                                       SimTK::Transform());
      b.mobod = mobod.getMobilizedBodyIndex();
    }
    ContactParams params;
    params.hunt_crossley = options.hunt_crossley;
    params.transition_velocity = options.transition_velocity;
    params.tolerance = options.penetration_tolerance;
    params.reference_length = reference_length;
    params.edge_slop = 1e-3 * reference_length;
    params.ground = scene.ground.enabled;
    params.ground_height = scene.ground.height;
    params.ground_friction = scene.ground.friction;
    ContactForce* contact_force = new ContactForce(matter, &bodies, params, &watchdog);
    SimTK::Force::Custom contact(forces, contact_force);  // owns contact_force
    // The settle only has to absorb the contacts' engagement: more dissipation there spares the
    // integrator most of the stiff start (the verdict thresholds apply after it).
    if (options.settle_time > 0.0) contact_force->SetHuntCrossley(options.settle_hunt_crossley);
    SimTK::Force::Custom damper(forces, new SettleDamper(matter, &bodies, options.settle_damping,
                                                         options.settle_angular_damping));

    // Pre-load the contacts: start each free body `initial_preload` contact sinks deeper per
    // level of the stack it sits on (level = 1 + the highest level of the lower bodies whose
    // bounding spheres overlap it), so that the integrator's first Jacobian sees engaged contacts
    // instead of surfaces exactly touching. Halves the cost of a check on stacks.
    std::vector<double> presink(bodies.size(), 0.0);
    if (options.initial_preload > 0.0) {
      std::vector<size_t> order;
      for (size_t k = 0; k < bodies.size(); ++k)
        order.push_back(k);
      std::sort(order.begin(), order.end(), [&](size_t x, size_t y) {
        return bodies[x].center.z() < bodies[y].center.z();
      });
      std::vector<int> level(bodies.size(), 0);
      for (size_t r = 0; r < order.size(); ++r) {
        const SimBody& b = bodies[order[r]];
        if (b.fixed) continue;
        // A lower body supports this one when its top meets this body's bottom (within a
        // sliver) and their footprints overlap; interleaved parts, such as a post standing in a
        // hole, do not count.
        int below = 0;
        const auto [b_lo, b_hi] = WorldBox(b);
        const double sliver = 0.05 * b.geometry->size;
        for (size_t q = 0; q < r; ++q) {
          const SimBody& o = bodies[order[q]];
          const auto [o_lo, o_hi] = WorldBox(o);
          const bool stacked = std::abs(o_hi.z() - b_lo.z()) <= sliver;
          const bool overlap = o_lo.x() < b_hi.x() && b_lo.x() < o_hi.x() && o_lo.y() < b_hi.y() &&
                               b_lo.y() < o_hi.y();
          if (stacked && overlap) below = std::max(below, level[order[q]]);
        }
        level[order[r]] = below + 1;
        presink[order[r]] = options.initial_preload * options.contact_sink * level[order[r]];
      }
    }
    SimTK::State state = system.realizeTopology();
    if (options.settle_time <= 0.0) damper.disable(state);
    for (const SimBody& b : bodies) {
      if (b.fixed) continue;
      const Eigen::Quaterniond& q = b.X_WB0.q;
      const SimTK::Rotation R(SimTK::Quaternion(q.w(), q.x(), q.y(), q.z()));
      const size_t k = static_cast<size_t>(&b - bodies.data());
      const Vector3d p0 = b.X_WB0.p - Vector3d(0, 0, presink[k]);
      matter.getMobilizedBody(b.mobod).setQToFitTransform(state, SimTK::Transform(R, ToSimTK(p0)));
    }
    system.realize(state, SimTK::Stage::Velocity);

    // Contacts switch on and off: low orders fail fewer Newton iterations (fewer Jacobians).
    BodyIntegrator integ(system, matter, &bodies, &watchdog, options.accuracy,
                         options.bdf_max_order, options.max_steps, params.edge_slop,
                         options.transition_velocity);
    integ.Initialize(state);
    JacobianModel model(bodies, integ.columns(), contact_force->model(), scene.gravity,
                        options.settle_damping, options.settle_angular_damping);
    model.SetSettling(options.settle_time > 0.0);
    integ.UseModel(&model);
    integ.SetAudit(audit);

    const double rot_tol = options.rotation_tolerance_deg * M_PI / 180.0;
    std::vector<double> z_settle(bodies.size());
    // |w| of each body at the last three settle checks, newest first (the drive test).
    std::vector<std::array<double, 3>> settle_w(bodies.size(), {0.0, 0.0, 0.0});
    const double drive_w = options.settle_drive_accel > 0.0 && options.settle_angular_damping > 0.0
                               ? options.settle_drive_accel / options.settle_angular_damping
                               : std::numeric_limits<double>::infinity();
    for (size_t k = 0; k < bodies.size(); ++k) {
      z_settle[k] = (bodies[k].X_WB0 * bodies[k].p_BoBcm).z();
    }
    bool settled = options.settle_time <= 0.0;
    const int checks =
        static_cast<int>(std::ceil(options.simulated_time / options.check_interval - 1e-9));
    auto fail = [&report](const SimBody& b, std::string reason) {
      report.stable = false;
      report.first_mover = b.scene_index;
      report.reason = std::move(reason);
    };
    report.stable = true;
    for (int step = 1; step <= checks && report.stable; ++step) {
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
        throw;
      }
      record();
      if (cancel.cancelled()) return Fail(ErrorCode::kCancelled, "stability check cancelled");
      if (wall_seconds() > options.max_wall_time_s || report.steps > options.max_steps) {
        report.stable = false;
        report.verdict = Verdict::kUndecided;
        report.reason = "budget exceeded at t=" + Num(report.simulated_time) + " s (" +
                        std::to_string(report.steps) + " steps)";
        break;
      }
      const SimTK::State& s = integ.state();
      const bool at_end = step == checks;
      // The settle ends at the first check at or after settle_time.
      const bool in_settle = !settled;
      double worst = 0.0;
      const SimBody* worst_body = nullptr;
      std::string worst_reason;
      auto note = [&](const SimBody& b, double ratio, std::string why) {
        if (ratio > 1.0 && ratio > worst) {
          worst = ratio;
          worst_body = &b;
          worst_reason = std::move(why);
        }
      };
      bool driven = false;
      for (size_t k = 0; k < bodies.size(); ++k) {
        const SimBody& b = bodies[k];
        if (b.fixed) continue;
        const SimTK::MobilizedBody& mb = matter.getMobilizedBody(b.mobod);
        const Matrix3d R = ToEigen(mb.getBodyRotation(s));
        const Vector3d p = ToEigen(mb.getBodyOriginLocation(s));
        const Vector3d w = ToEigen(mb.getBodyAngularVelocity(s));
        const Vector3d com = R * b.p_BoBcm + p;
        const Vector3d v = ToEigen(mb.getBodyOriginVelocity(s)) + w.cross(com - p);
        const Vector3d com0 = b.X_WB0 * b.p_BoBcm;
        const double scale = b.tolerance_scale;
        report.max_linear_speed = std::max(report.max_linear_speed, v.norm());
        report.max_angular_speed = std::max(report.max_angular_speed, w.norm());
        const double drift = (com - com0).head<2>().norm();
        const double angle = RotationAngle(b.X_WB0.q, R);
        note(b, drift / (options.drift_tolerance * scale),
             "drifted " + Num(drift * 1e3) + " mm horizontally");
        note(b, angle / rot_tol, "rotated " + Num(angle * 180.0 / M_PI) + " deg");
        if (in_settle) {
          // The damper stops a free rotation within 1 / settle_angular_damping s, and contact
          // rocking decays from check to check; an angular velocity that holds for three checks
          // is driven by an unbalanced torque (a body tipping), so the settle can end now.
          std::array<double, 3>& h = settle_w[k];
          h = {w.norm(), h[0], h[1]};
          constexpr double kHeld = 0.95;
          driven = driven || (h[2] >= drive_w && h[1] >= kHeld * h[2] && h[0] >= kHeld * h[1]);
          const double dz = std::abs(com.z() - com0.z());
          note(b, dz / (options.settle_vertical_tolerance * scale),
               "moved " + Num(dz * 1e3) + " mm vertically while settling");
        } else {
          const double dz = std::abs(com.z() - z_settle[k]);
          note(b, dz / (options.vertical_tolerance * scale),
               "moved " + Num(dz * 1e3) + " mm vertically");
          note(b, v.norm() / (options.lin_vel_threshold * scale),
               "linear speed " + Num(v.norm()) + " m/s");
          note(b, w.norm() / options.ang_vel_threshold,
               "angular speed " + Num(w.norm()) + " rad/s");
          if (at_end) {
            note(b, v.norm() / (options.rest_lin_vel * scale),
                 "not at rest: " + Num(v.norm()) + " m/s");
            note(b, w.norm() / options.rest_ang_vel, "not at rest: " + Num(w.norm()) + " rad/s");
          }
        }
      }
      if (worst_body != nullptr) {
        fail(*worst_body, worst_reason + " at t=" + Num(report.simulated_time) + " s");
        break;
      }
      if (in_settle && (t >= options.settle_time - 1e-12 || driven)) {
        // End of the settle: start again from rest without the damper.
        SimTK::State& us = integ.ReportedState();
        us.updU() = 0;
        damper.disable(us);
        model.SetSettling(false);
        contact_force->SetHuntCrossley(options.hunt_crossley);
        integ.Restart();
        const SimTK::State& rs = integ.state();
        system.realize(rs, SimTK::Stage::Position);
        for (size_t k = 0; k < bodies.size(); ++k) {
          if (bodies[k].fixed) continue;
          const SimTK::MobilizedBody& mb = matter.getMobilizedBody(bodies[k].mobod);
          z_settle[k] = ToEigen(mb.findStationLocationInGround(rs, ToSimTK(bodies[k].p_BoBcm))).z();
        }
        settled = true;
      }
    }
  } catch (const Abort& abort) {
    if (abort.cancelled) return Fail(ErrorCode::kCancelled, "stability check cancelled");
    report.stable = false;
    report.verdict = Verdict::kUndecided;
    report.reason = "wall-time budget exceeded at t=" + Num(report.simulated_time) + " s";
  } catch (const std::exception& e) {
    if (watchdog.cancelled()) return Fail(ErrorCode::kCancelled, "stability check cancelled");
    report.stable = false;
    report.verdict = Verdict::kUndecided;
    if (watchdog.expired()) {
      report.reason = "wall-time budget exceeded at t=" + Num(report.simulated_time) + " s";
    } else {
      report.reason =
          "integration failed after t=" + Num(report.simulated_time) + " s: " + e.what();
    }
  }
  if (report.stable) {
    report.verdict = Verdict::kStable;
  } else if (report.verdict != Verdict::kUndecided) {
    report.verdict = Verdict::kUnstable;
  }
  if (report.first_mover >= 0) report.first_mover = scene.bodies[report.first_mover].id;
  report.wall_time = wall_seconds();
  return report;
}

std::vector<SimBody> MakeBodies(const Scene& scene, const SceneGeometry& geometry, uint64_t mask,
                                const StabilityOptions& options) {
  const std::vector<double> loads = EstimateLoads(scene, geometry);
  // The bodies of this configuration; fixed bodies are always present.
  std::vector<SimBody> bodies;
  for (size_t i = 0; i < scene.bodies.size(); ++i) {
    const Body& body = scene.bodies[i];
    const bool present = body.fixed || (i < 64 && ((mask >> i) & 1u));
    if (!present) continue;
    SimBody b;
    b.scene_index = static_cast<int>(i);
    b.fixed = body.fixed;
    b.geometry = &geometry.bodies[i];
    for (const ConvexPolytope& piece : b.geometry->pieces) {
      b.edges.push_back(EdgeAdjacency(piece));
    }
    b.friction = body.friction;
    b.stiffness = std::max(options.min_stiffness, loads[i] / (4.0 * options.contact_sink));
    b.mass = body.mass_properties.mass;
    b.p_BoBcm = body.mass_properties.p_BoBcm;
    {
      const Vector3d& c = b.p_BoBcm;
      b.inertia_o = body.mass_properties.I_Bcm +
                    b.mass * (c.squaredNorm() * Matrix3d::Identity() - c * c.transpose());
    }
    b.tolerance_scale = std::max(1.0, b.geometry->size / kSizeScaleLength);
    b.X_WB0 = body.X_WB;
    b.R = body.X_WB.q.toRotationMatrix();
    b.p = body.X_WB.p;
    PoseBody(&b);
    bodies.push_back(std::move(b));
  }
  return bodies;
}

// Adds the cost of `part` to `total` (its counters and speeds; not its verdict).
void AddCost(const StabilityReport& part, StabilityReport* total) {
  total->max_linear_speed = std::max(total->max_linear_speed, part.max_linear_speed);
  total->max_angular_speed = std::max(total->max_angular_speed, part.max_angular_speed);
  total->steps += part.steps;
  total->realizations += part.realizations;
  total->jacobians += part.jacobians;
  total->jacobian_realizations += part.jacobian_realizations;
  total->factorizations += part.factorizations;
  total->attempts += part.attempts;
  total->simulated_time = part.simulated_time;
}

void AddAudit(const JacobianAudit& part, JacobianAudit* total) {
  if (total == nullptr) return;
  total->compared += part.compared;
  total->fallbacks += part.fallbacks;
  total->max_error = std::max(total->max_error, part.max_error);
  total->realizations += part.realizations;
}

// One island: the first attempt with the options as given, then each fallback while the last
// attempt could not decide. Every attempt gets half of what is left of the wall-time budget,
// the last one all of it, so an attempt that runs out still leaves time for the next.
Result<StabilityReport> DecideIsland(const Scene& scene, const SceneGeometry& geometry,
                                     uint64_t mask, const StabilityOptions& options,
                                     const CancelToken& cancel, JacobianAudit* audit,
                                     double wall_budget_s) {
  const auto start = std::chrono::steady_clock::now();
  const std::vector<StabilityFallback>& fallbacks = StabilityFallbacks();
  const int tries = 1 + std::min<int>(options.max_fallbacks, static_cast<int>(fallbacks.size()));
  StabilityReport total;
  std::vector<std::string> failures;
  StabilityOptions attempt = options;
  for (int k = 0; k < tries; ++k) {
    if (k > 0) fallbacks[k - 1].apply(&attempt);
    const double spent =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double left = wall_budget_s - spent;
    if (left <= 0.0) break;
    attempt.max_wall_time_s = k + 1 < tries ? left / 2.0 : left;
    JacobianAudit part_audit;
    auto r = Simulate(scene, geometry, mask, attempt, cancel, audit ? &part_audit : nullptr);
    if (!r) return r;
    AddAudit(part_audit, audit);
    AddCost(*r, &total);
    if (r->verdict != Verdict::kUndecided) {
      total.verdict = r->verdict;
      total.stable = r->stable;
      total.first_mover = r->first_mover;
      total.reason = r->reason;
      if (k > 0) total.fallback = fallbacks[k - 1].name;
      total.wall_time =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      return total;
    }
    failures.push_back((k == 0 ? std::string("as given") : std::string(fallbacks[k - 1].name)) +
                       ": " + r->reason);
  }
  total.verdict = Verdict::kUndecided;
  total.stable = false;
  total.reason = "could not decide";
  for (size_t k = 0; k < failures.size(); ++k)
    total.reason += (k == 0 ? " (" : "; ") + failures[k];
  if (!failures.empty()) total.reason += ")";
  total.wall_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return total;
}

Result<StabilityReport> RunCheck(const Scene& scene, const SceneGeometry& geometry, uint64_t mask,
                                 const StabilityOptions& options, const CancelToken& cancel,
                                 JacobianAudit* audit) {
  if (auto ok = options.Validate("/stability"); !ok) return tl::unexpected(ok.error());
  if (geometry.bodies.size() != scene.bodies.size()) {
    return Fail(ErrorCode::kInvalidArgument, "geometry does not belong to the scene");
  }
  const auto wall_start = std::chrono::steady_clock::now();
  auto wall_seconds = [&wall_start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  };
  const std::vector<SimBody> bodies = MakeBodies(scene, geometry, mask, options);
  const double reference_length = ReferenceLength(geometry);

  // Bodies that do not touch do not interact until one of them moves, and a configuration is
  // stable only if nothing moves: each island is checked alone, in order, until one falls.
  // Checked together, an island would also share the integrator's error norm with the others
  // (an RMS over all coordinates) and be integrated more loosely than alone; apart, the
  // verdict of an island is the same with or without optimization C. An undecided island does
  // not stop the others: one that falls still decides the configuration.
  std::vector<uint64_t> islands = Islands(bodies, 1e-3 * reference_length);
  if (islands.empty()) islands.push_back(mask);
  StabilityReport report;
  report.verdict = Verdict::kStable;
  std::vector<std::string> fallbacks;
  std::string undecided;
  for (uint64_t island : islands) {
    auto r = DecideIsland(scene, geometry, islands.size() > 1 ? island : mask, options, cancel,
                          audit, options.max_wall_time_s - wall_seconds());
    if (!r) return r;
    AddCost(*r, &report);
    if (!r->fallback.empty()) fallbacks.push_back(r->fallback);
    if (r->verdict == Verdict::kUnstable) {
      report.verdict = Verdict::kUnstable;
      report.first_mover = r->first_mover;
      report.reason = r->reason;
      break;
    }
    if (r->verdict == Verdict::kUndecided && undecided.empty()) undecided = r->reason;
  }
  if (report.verdict != Verdict::kUnstable && !undecided.empty()) {
    report.verdict = Verdict::kUndecided;
    report.reason = undecided;
  }
  report.stable = report.verdict == Verdict::kStable;
  for (size_t k = 0; k < fallbacks.size(); ++k)
    report.fallback += (k == 0 ? "" : ", ") + fallbacks[k];
  report.wall_time = wall_seconds();
  return report;
}

}  // namespace

Result<StabilityReport> CheckStability(const Scene& scene, const SceneGeometry& geometry,
                                       uint64_t mask, const StabilityOptions& options,
                                       const CancelToken& cancel) {
  return RunCheck(scene, geometry, mask, options, cancel, nullptr);
}

const std::vector<StabilityFallback>& StabilityFallbacks() {
  static const std::vector<StabilityFallback> kFallbacks = {
      {"bdf_max_order=5",
       [](StabilityOptions* o) {
         o->bdf_max_order = 5;
       }},
      {"transition_velocity x10",
       [](StabilityOptions* o) {
         o->transition_velocity = std::min(1.0, 10.0 * o->transition_velocity);
       }},
  };
  return kFallbacks;
}

Result<StabilityReport> CheckStabilityAudited(const Scene& scene, const SceneGeometry& geometry,
                                              uint64_t mask, const StabilityOptions& options,
                                              JacobianAudit* audit) {
  *audit = JacobianAudit();
  return RunCheck(scene, geometry, mask, options, CancelToken(), audit);
}

}  // namespace dismantle
