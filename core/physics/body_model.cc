#include "core/physics/body_model.h"

#include <algorithm>
#include <numeric>

namespace dismantle {

using Eigen::Matrix3d;
using Eigen::Vector3d;

std::vector<BodyModel> MakeBodyModels(const Scene& scene, const SceneGeometry& geometry,
                                      uint64_t mask, const StabilityOptions& options) {
  const std::vector<double> loads = EstimateLoads(scene, geometry);
  std::vector<BodyModel> bodies;
  for (size_t i = 0; i < scene.bodies.size(); ++i) {
    const Body& body = scene.bodies[i];
    const bool present = body.fixed || (i < 64 && ((mask >> i) & 1u));
    if (!present) continue;
    BodyModel b;
    b.scene_index = static_cast<int>(i);
    b.fixed = body.fixed;
    b.geometry = &geometry.bodies[i];
    for (const ConvexPolytope& piece : b.geometry->pieces)
      b.edges.push_back(EdgeAdjacency(piece));
    b.friction = body.friction;
    // A face of four corners carries the load at a sink of contact_sink.
    b.stiffness = std::max(options.min_stiffness, loads[i] / (4.0 * options.contact_sink));
    b.mass = body.mass_properties.mass;
    b.p_BoBcm = body.mass_properties.p_BoBcm;
    const Vector3d& c = b.p_BoBcm;
    b.inertia_o = body.mass_properties.I_Bcm +
                  b.mass * (c.squaredNorm() * Matrix3d::Identity() - c * c.transpose());
    b.tolerance_scale = std::max(1.0, b.geometry->size / kSizeScaleLength);
    b.X_WB0 = body.X_WB;
    bodies.push_back(std::move(b));
  }
  return bodies;
}

std::vector<BodyPose> GivenPoses(const std::vector<BodyModel>& bodies) {
  std::vector<BodyPose> poses(bodies.size());
  for (size_t k = 0; k < bodies.size(); ++k) {
    poses[k].R = bodies[k].X_WB0.q.toRotationMatrix();
    poses[k].p = bodies[k].X_WB0.p;
    PoseGeometry(bodies[k], &poses[k]);
  }
  return poses;
}

void PoseGeometry(const BodyModel& body, BodyPose* pose) {
  const std::vector<ConvexPolytope>& pieces = body.geometry->pieces;
  pose->world.resize(pieces.size());
  for (size_t k = 0; k < pieces.size(); ++k)
    PoseWorldPolytope(pieces[k], body.edges[k], pose->R, pose->p, &pose->world[k]);
  const std::vector<BodySphere>& spheres = body.geometry->spheres;
  pose->sphere_centers.resize(spheres.size());
  for (size_t k = 0; k < spheres.size(); ++k)
    pose->sphere_centers[k] = pose->R * spheres[k].center + pose->p;
  pose->center = pose->R * body.geometry->center + pose->p;
}

void MoveBody(const BodyModel& body, const Matrix3d& R, const Vector3d& p, BodyPose* pose) {
  if (R == pose->R && p == pose->p) return;
  pose->R = R;
  pose->p = p;
  PoseGeometry(body, pose);
}

std::pair<Vector3d, Vector3d> WorldBox(const BodyModel& body, const BodyPose& pose) {
  Vector3d lo = Vector3d::Constant(1e300), hi = -lo;
  for (const WorldPolytope& w : pose.world) {
    lo = lo.cwiseMin(w.lo);
    hi = hi.cwiseMax(w.hi);
  }
  for (size_t k = 0; k < pose.sphere_centers.size(); ++k) {
    const Vector3d r = Vector3d::Constant(body.geometry->spheres[k].radius);
    lo = lo.cwiseMin(pose.sphere_centers[k] - r);
    hi = hi.cwiseMax(pose.sphere_centers[k] + r);
  }
  return {lo, hi};
}

double ReferenceLength(const SceneGeometry& geometry) {
  std::vector<double> sizes;
  for (const BodyGeometry& g : geometry.bodies)
    sizes.push_back(g.size);
  if (sizes.empty()) return kSizeScaleLength;
  std::sort(sizes.begin(), sizes.end());
  constexpr double kSmallest = 1e-4;  // m: below this a "body" is a numerical sliver
  return std::max(sizes[sizes.size() / 2], kSmallest);
}

std::vector<double> EstimateLoads(const Scene& scene, const SceneGeometry& geometry) {
  const size_t n = scene.bodies.size();
  std::vector<int> component(n);
  std::iota(component.begin(), component.end(), 0);
  auto find = [&component](int x) {
    while (component[x] != x)
      x = component[x] = component[component[x]];
    return x;
  };
  // Bounding spheres within 5 % of touching count as connected.
  constexpr double kReach = 1.05;
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i + 1; j < n; ++j) {
      if (scene.bodies[i].fixed || scene.bodies[j].fixed) continue;
      const Vector3d ci = scene.bodies[i].X_WB * geometry.bodies[i].center;
      const Vector3d cj = scene.bodies[j].X_WB * geometry.bodies[j].center;
      const double reach = kReach * (geometry.bodies[i].radius + geometry.bodies[j].radius);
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
  for (size_t i = 0; i < n; ++i)
    load[i] = scene.bodies[i].fixed ? 0.0 : weight[find(static_cast<int>(i))];
  return load;
}

}  // namespace dismantle
