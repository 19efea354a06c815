#include "core/physics/contact_model.h"

namespace dismantle {

using Eigen::Vector3d;

ContactParams MakeContactParams(const Scene& scene, const StabilityOptions& options,
                                double reference_length) {
  ContactParams params;
  params.hunt_crossley = options.hunt_crossley;
  params.transition_velocity = options.transition_velocity;
  params.tolerance = options.penetration_tolerance;
  params.reference_length = reference_length;
  params.edge_slop = kEdgeSlopFraction * reference_length;
  params.ground = scene.ground.enabled;
  params.ground_height = scene.ground.height;
  params.ground_friction = scene.ground.friction;
  return params;
}

const std::vector<ContactPoint>& ContactModel::Points(const std::vector<BodyModel>& bodies,
                                                      const std::vector<BodyPose>& poses, size_t i,
                                                      size_t j) {
  const size_t n = bodies.size();
  if (pairs_.size() != n * n) pairs_.assign(n * n, PairCache());
  PairCache& cache = pairs_[i * n + j];  // the diagonal holds the ground pairs
  const BodyPose& a = poses[i];
  const BodyPose& b = poses[j];
  const bool same =
      cache.valid && a.R == cache.Ra && a.p == cache.pa && b.R == cache.Rb && b.p == cache.pb;
  if (!same) {
    cache.valid = true;
    cache.Ra = a.R;
    cache.pa = a.p;
    cache.Rb = b.R;
    cache.pb = b.p;
    cache.points.clear();
    Compute(bodies, poses, i, j, &cache.points, &cache.hints);
  }
  return cache.points;
}

void ContactModel::ComputePoints(const std::vector<BodyModel>& bodies,
                                 const std::vector<BodyPose>& poses, size_t i, size_t j,
                                 std::vector<ContactPoint>* out) {
  out->clear();
  const size_t n = bodies.size();
  if (i != j && !Reaches(bodies, poses, i, j)) return;
  scratch_hints_.clear();
  if (pairs_.size() == n * n) scratch_hints_ = pairs_[i * n + j].hints;
  Compute(bodies, poses, i, j, out, &scratch_hints_);
}

// Two bodies can touch: not both fixed, and bounding spheres within a reference length.
bool ContactModel::Reaches(const std::vector<BodyModel>& bodies, const std::vector<BodyPose>& poses,
                           size_t i, size_t j) const {
  const BodyModel& a = bodies[i];
  const BodyModel& b = bodies[j];
  if (a.fixed && b.fixed) return false;
  const double reach = a.geometry->radius + b.geometry->radius + params_.reference_length;
  return (poses[i].center - poses[j].center).squaredNorm() <= reach * reach;
}

void ContactModel::Compute(const std::vector<BodyModel>& bodies, const std::vector<BodyPose>& poses,
                           size_t i, size_t j, std::vector<ContactPoint>* points,
                           std::vector<SatHint>* hints) const {
  const BodyModel& a = bodies[i];
  if (i == j) {
    if (!params_.ground || a.fixed) return;
    const BodyPose& pose = poses[i];
    for (const WorldPolytope& piece : pose.world)
      CollideGroundPolytope(params_.ground_height, piece, params_.tolerance, points);
    for (size_t s = 0; s < pose.sphere_centers.size(); ++s) {
      CollideGroundSphere(params_.ground_height, pose.sphere_centers[s],
                          a.geometry->spheres[s].radius, params_.tolerance, points);
    }
    return;
  }
  if (!Reaches(bodies, poses, i, j)) return;
  Collide(a, poses[i], bodies[j], poses[j], points, hints);
}

void ContactModel::Collide(const BodyModel& ma, const BodyPose& a, const BodyModel& mb,
                           const BodyPose& b, std::vector<ContactPoint>* points,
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
    for (size_t s = 0; s < b.sphere_centers.size(); ++s)
      CollidePolytopeSphere(pa, b.sphere_centers[s], mb.geometry->spheres[s].radius, tol, points);
  }
  for (size_t s = 0; s < a.sphere_centers.size(); ++s) {
    const double radius = ma.geometry->spheres[s].radius;
    const size_t first = points->size();
    for (const WorldPolytope& pb : b.world)
      CollidePolytopeSphere(pb, a.sphere_centers[s], radius, tol, points);
    // Those points have the polytope (B) first: flip them to run from A to B.
    for (size_t k = first; k < points->size(); ++k)
      (*points)[k].normal = -(*points)[k].normal;
    for (size_t t = 0; t < b.sphere_centers.size(); ++t) {
      CollideSpheres(a.sphere_centers[s], radius, b.sphere_centers[t],
                     mb.geometry->spheres[t].radius, tol, points);
    }
  }
}

}  // namespace dismantle
