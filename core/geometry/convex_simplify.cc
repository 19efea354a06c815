#include <algorithm>
#include <cmath>
#include <vector>

#include "core/geometry/convex_polytope.h"

namespace dismantle {
namespace {

using Eigen::Vector3d;

double FaceArea(const ConvexPolytope& poly, const ConvexPolytope::Face& face) {
  Vector3d n = Vector3d::Zero();
  for (size_t i = 0; i < face.loop.size(); ++i) {
    n += poly.vertices[face.loop[i]].cross(poly.vertices[face.loop[(i + 1) % face.loop.size()]]);
  }
  return 0.5 * n.norm();
}

}  // namespace

Result<ConvexPolytope> SimplifyPolytope(const ConvexPolytope& polytope, double angle_rad,
                                        double relative_tolerance) {
  if (polytope.faces.size() <= 8 || angle_rad <= 0.0) return polytope;
  // Cluster face normals greedily, largest faces first, so that flat contact faces keep their
  // exact normal and finely tessellated fillets collapse into a few planes.
  std::vector<size_t> order(polytope.faces.size());
  std::vector<double> area(polytope.faces.size());
  for (size_t i = 0; i < order.size(); ++i) {
    order[i] = i;
    area[i] = FaceArea(polytope, polytope.faces[i]);
  }
  std::stable_sort(order.begin(), order.end(), [&area](size_t a, size_t b) {
    return area[a] > area[b];
  });
  const double cos_limit = std::cos(angle_rad);
  // A face joins a cluster only if no vertex of it lies more than `slack` outside the cluster's
  // plane: the simplified polytope then stays within about `slack` of the original.
  const double slack = relative_tolerance * polytope.radius;
  std::vector<Vector3d> normals;
  std::vector<double> offsets;
  for (size_t i : order) {
    const ConvexPolytope::Face& face = polytope.faces[i];
    bool joined = false;
    for (size_t c = 0; c < normals.size() && !joined; ++c) {
      if (normals[c].dot(face.normal) < cos_limit) continue;
      double reach = -1e300;
      for (int v : face.loop)
        reach = std::max(reach, normals[c].dot(polytope.vertices[v]));
      if (reach <= offsets[c] + slack) joined = true;
    }
    if (!joined) {
      normals.push_back(face.normal);
      offsets.push_back(face.offset);
    }
  }
  if (normals.size() >= polytope.faces.size()) return polytope;
  // Supporting planes: the simplified polytope contains the original.
  for (size_t c = 0; c < normals.size(); ++c) {
    for (const Vector3d& v : polytope.vertices)
      offsets[c] = std::max(offsets[c], normals[c].dot(v));
  }
  // Vertices of the half-space intersection: every triple of planes, kept when inside all.
  const double eps = 1e-9 * std::max(polytope.radius, 1e-9);
  std::vector<Vector3d> points;
  const size_t k = normals.size();
  for (size_t a = 0; a < k; ++a) {
    for (size_t b = a + 1; b < k; ++b) {
      const Vector3d ab = normals[a].cross(normals[b]);
      if (ab.norm() < 1e-9) continue;
      for (size_t c = b + 1; c < k; ++c) {
        const double det = ab.dot(normals[c]);
        if (std::abs(det) < 1e-9) continue;
        const Vector3d p = (offsets[a] * normals[b].cross(normals[c]) +
                            offsets[b] * normals[c].cross(normals[a]) + offsets[c] * ab) /
                           det;
        bool inside = true;
        for (size_t m = 0; m < k && inside; ++m)
          inside = normals[m].dot(p) <= offsets[m] + eps;
        // A far vertex means nearly parallel planes met outside the part: keep the original.
        if (inside && (p - polytope.centroid).norm() > 3.0 * polytope.radius) return polytope;
        if (inside) points.push_back(p);
      }
    }
  }
  auto hull = ConvexHull(points);
  if (!hull) return polytope;
  return hull;
}

}  // namespace dismantle
