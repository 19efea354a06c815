// The contact graph with FCL 0.7: every shape as an FCL object posed in the world, an AABB
// prune inflated by the tolerance, then collide (touching or overlapping) or distance (closer
// than the tolerance) per pair of objects of two bodies.

#include "core/geometry/contact_graph.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/distance.h>

#include "core/geometry/fcl_shapes.h"

namespace dismantle {
namespace {

// One FCL object of a body, with its world bounding box and lowest world height.
struct WorldObject {
  std::unique_ptr<fcl::CollisionObjectd> object;
  Eigen::Vector3d lo;
  Eigen::Vector3d hi;
};

// All objects of one body and their union box.
struct WorldBody {
  std::vector<WorldObject> objects;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300);
  Eigen::Vector3d hi = Eigen::Vector3d::Constant(-1e300);
  double lowest_z = 1e300;
};

// The lowest world z of a primitive posed at X_WP (exact for boxes, spheres, cylinders, meshes).
double LowestZ(const PrimitiveShape& shape, const Pose& X_WP) {
  const Eigen::Matrix3d R = X_WP.q.normalized().toRotationMatrix();
  if (const auto* box = std::get_if<BoxShape>(&shape)) {
    return X_WP.p.z() - 0.5 * R.row(2).cwiseAbs().dot(box->size);
  }
  if (const auto* sphere = std::get_if<SphereShape>(&shape)) {
    return X_WP.p.z() - sphere->radius;
  }
  if (const auto* cyl = std::get_if<CylinderShape>(&shape)) {
    const double az = std::min(std::abs(R(2, 2)), 1.0);
    return X_WP.p.z() - 0.5 * cyl->length * az - cyl->radius * std::sqrt(1.0 - az * az);
  }
  const auto& mesh = std::get<MeshShape>(shape);
  double lowest = 1e300;
  for (const Eigen::Vector3d& v : mesh.mesh->vertices)
    lowest = std::min(lowest, (X_WP * v).z());
  return lowest;
}

// Adds one primitive posed at X_WP to `body`. False if the shape has no geometry (unresolved).
bool AddObject(const PrimitiveShape& shape, const Pose& X_WP, WorldBody* body) {
  std::shared_ptr<fcl::CollisionGeometryd> geometry = MakeFclGeometry(shape);
  if (!geometry) return false;
  WorldObject out;
  out.object = std::make_unique<fcl::CollisionObjectd>(geometry, ToFcl(X_WP));
  out.object->computeAABB();
  out.lo = out.object->getAABB().min_;
  out.hi = out.object->getAABB().max_;
  body->lo = body->lo.cwiseMin(out.lo);
  body->hi = body->hi.cwiseMax(out.hi);
  body->lowest_z = std::min(body->lowest_z, LowestZ(shape, X_WP));
  body->objects.push_back(std::move(out));
  return true;
}

bool BoxesOverlap(const Eigen::Vector3d& lo_a, const Eigen::Vector3d& hi_a,
                  const Eigen::Vector3d& lo_b, const Eigen::Vector3d& hi_b, double margin) {
  return (lo_a.array() <= hi_b.array() + margin).all() &&
         (lo_b.array() <= hi_a.array() + margin).all();
}

// Signed distance and nearest points of two objects, or nothing if they are apart by more
// than `tolerance`. Touching or overlapping gives minus the penetration depth FCL reports.
bool Measure(const fcl::CollisionObjectd& a, const fcl::CollisionObjectd& b, double tolerance,
             ContactPair* out) {
  fcl::CollisionRequestd request(1, /*enable_contact=*/true);
  fcl::CollisionResultd result;
  if (fcl::collide(&a, &b, request, result) > 0) {
    const fcl::Contactd& contact = result.getContact(0);
    out->distance = -std::max(contact.penetration_depth, 0.0);
    out->p_Wa = contact.pos;
    out->p_Wb = contact.pos;
    return true;
  }
  fcl::DistanceRequestd distance_request(/*enable_nearest_points=*/true);
  fcl::DistanceResultd distance_result;
  const double d = fcl::distance(&a, &b, distance_request, distance_result);
  if (!(d < tolerance)) return false;
  out->distance = std::max(d, 0.0);
  out->p_Wa = distance_result.nearest_points[0];
  out->p_Wb = distance_result.nearest_points[1];
  return true;
}

}  // namespace

Result<ContactGraph> BuildContactGraph(const Scene& scene, const ContactGraphOptions& options,
                                       const CancelToken& cancel) {
  const size_t n = scene.bodies.size();
  if (n > static_cast<size_t>(kMaxBodies)) {
    return Fail(ErrorCode::kInvalidArgument,
                "a scene has at most " + std::to_string(kMaxBodies) + " bodies");
  }
  ContactGraph graph;
  graph.adjacency.assign(n, 0);
  for (size_t i = 0; i < n && i < 64; ++i) {
    if (scene.bodies[i].fixed) graph.fixed |= uint64_t{1} << i;
  }
  try {
    std::vector<WorldBody> bodies(n);
    for (size_t i = 0; i < n; ++i) {
      const Body& body = scene.bodies[i];
      bool ok = true;
      if (const auto* compound = std::get_if<CompoundShape>(&body.shape)) {
        for (const CompoundPart& part : compound->parts) {
          ok = ok && AddObject(part.shape, body.X_WB * part.X_BP, &bodies[i]);
        }
      } else {
        std::visit(
            [&](const auto& s) {
              using S = std::decay_t<decltype(s)>;
              if constexpr (!std::is_same_v<S, CompoundShape>) {
                ok = AddObject(s, body.X_WB, &bodies[i]);
              }
            },
            body.shape);
      }
      if (!ok || bodies[i].objects.empty()) {
        return FailField("/bodies/" + std::to_string(i) + "/shape", "shape has no geometry");
      }
    }

    double tolerance = options.tolerance;
    if (!(tolerance > 0.0)) {
      std::vector<double> sizes;
      for (const WorldBody& b : bodies)
        sizes.push_back((b.hi - b.lo).maxCoeff());
      std::nth_element(sizes.begin(), sizes.begin() + sizes.size() / 2, sizes.end());
      const double median = sizes.empty() ? 0.0 : sizes[sizes.size() / 2];
      tolerance = std::max(1e-3 * median, 1e-5);
    }

    for (size_t i = 0; i < n; ++i) {
      if (scene.ground.enabled && bodies[i].lowest_z - scene.ground.height <= tolerance) {
        graph.on_ground |= uint64_t{1} << i;
      }
      for (size_t j = i + 1; j < n; ++j) {
        if (!BoxesOverlap(bodies[i].lo, bodies[i].hi, bodies[j].lo, bodies[j].hi, tolerance)) {
          continue;
        }
        // The closest pair of objects of the two bodies decides.
        bool touching = false;
        ContactPair best;
        for (const WorldObject& oa : bodies[i].objects) {
          for (const WorldObject& ob : bodies[j].objects) {
            if (!BoxesOverlap(oa.lo, oa.hi, ob.lo, ob.hi, tolerance)) continue;
            if (cancel.cancelled()) {
              return cancel.expired()
                         ? Fail(ErrorCode::kDeadlineExceeded,
                                "the contact graph was not done within the time allowed")
                         : Fail(ErrorCode::kCancelled, "the contact graph was cancelled");
            }
            ContactPair pair;
            if (!Measure(*oa.object, *ob.object, tolerance, &pair)) continue;
            if (!touching || pair.distance < best.distance) best = pair;
            touching = true;
          }
        }
        if (!touching) continue;
        best.a = static_cast<int>(i);
        best.b = static_cast<int>(j);
        graph.pairs.push_back(best);
        graph.adjacency[i] |= uint64_t{1} << j;
        graph.adjacency[j] |= uint64_t{1} << i;
      }
    }
  } catch (const std::exception& e) {
    return Fail(ErrorCode::kInternal, std::string("FCL failed: ") + e.what());
  }
  return graph;
}

std::vector<uint64_t> Clusters(const ContactGraph& graph, uint64_t mask) {
  std::vector<uint64_t> clusters;
  const int n = static_cast<int>(graph.adjacency.size());
  if (n < 64) mask &= (uint64_t{1} << n) - 1;
  mask &= ~graph.fixed;
  uint64_t left = mask;
  while (left != 0) {
    // Flood from the lowest remaining body through bodies of the mask only.
    uint64_t cluster = left & (~left + 1);
    uint64_t frontier = cluster;
    while (frontier != 0) {
      const int i = __builtin_ctzll(frontier);
      frontier &= frontier - 1;
      const uint64_t fresh = graph.adjacency[i] & mask & ~cluster;
      cluster |= fresh;
      frontier |= fresh;
    }
    clusters.push_back(cluster);
    left &= ~cluster;
  }
  return clusters;
}

}  // namespace dismantle
