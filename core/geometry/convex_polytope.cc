#include "core/geometry/convex_polytope.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include <Eigen/Geometry>

namespace dismantle {

ConvexPolytope MakePolytope(std::vector<Eigen::Vector3d> vertices,
                            std::vector<std::vector<int>> faces) {
  ConvexPolytope poly;
  poly.vertices = std::move(vertices);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& v : poly.vertices)
    sum += v;
  if (!poly.vertices.empty()) poly.centroid = sum / static_cast<double>(poly.vertices.size());
  for (const Eigen::Vector3d& v : poly.vertices) {
    poly.radius = std::max(poly.radius, (v - poly.centroid).norm());
  }
  std::map<std::pair<int, int>, bool> seen;
  for (std::vector<int>& loop : faces) {
    ConvexPolytope::Face face;
    // Newell's method: robust normal of a planar polygon.
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < loop.size(); ++i) {
      const Eigen::Vector3d& a = poly.vertices[loop[i]];
      const Eigen::Vector3d& b = poly.vertices[loop[(i + 1) % loop.size()]];
      n += a.cross(b);
      c += a;
      const int lo = std::min(loop[i], loop[(i + 1) % loop.size()]);
      const int hi = std::max(loop[i], loop[(i + 1) % loop.size()]);
      if (seen.emplace(std::make_pair(lo, hi), true).second) poly.edges.push_back({lo, hi});
    }
    c /= static_cast<double>(loop.size());
    face.normal = n.normalized();
    face.offset = face.normal.dot(c);
    face.loop = std::move(loop);
    poly.faces.push_back(std::move(face));
  }
  return poly;
}

ConvexPolytope MakeBoxPolytope(const Eigen::Vector3d& size) {
  const Eigen::Vector3d h = 0.5 * size;
  std::vector<Eigen::Vector3d> v;
  for (int i = 0; i < 8; ++i) {
    v.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(), (i & 4) ? h.z() : -h.z());
  }
  // Loops counter-clockwise seen from outside.
  std::vector<std::vector<int>> f = {
      {0, 4, 6, 2},  // -x
      {1, 3, 7, 5},  // +x
      {0, 1, 5, 4},  // -y
      {2, 6, 7, 3},  // +y
      {0, 2, 3, 1},  // -z
      {4, 5, 7, 6},  // +z
  };
  return MakePolytope(std::move(v), std::move(f));
}

ConvexPolytope MakeCylinderPolytope(double radius, double length, int sides) {
  sides = std::max(sides, 3);
  std::vector<Eigen::Vector3d> v;
  const double h = 0.5 * length;
  for (int k = 0; k < sides; ++k) {
    const double a = 2.0 * M_PI * k / sides;
    v.emplace_back(radius * std::cos(a), radius * std::sin(a), -h);
  }
  for (int k = 0; k < sides; ++k) {
    const double a = 2.0 * M_PI * k / sides;
    v.emplace_back(radius * std::cos(a), radius * std::sin(a), h);
  }
  std::vector<std::vector<int>> f;
  std::vector<int> bottom, top;
  for (int k = 0; k < sides; ++k) {
    bottom.push_back(sides - 1 - k);  // seen from below: clockwise in +z view
    top.push_back(sides + k);
    const int k1 = (k + 1) % sides;
    f.push_back({k, k1, sides + k1, sides + k});
  }
  f.push_back(std::move(bottom));
  f.push_back(std::move(top));
  return MakePolytope(std::move(v), std::move(f));
}

double PolytopeVolume(const ConvexPolytope& polytope) {
  // Sum of pyramids from the centroid to each face.
  double volume = 0.0;
  for (const ConvexPolytope::Face& face : polytope.faces) {
    const Eigen::Vector3d& a = polytope.vertices[face.loop[0]];
    for (size_t i = 1; i + 1 < face.loop.size(); ++i) {
      const Eigen::Vector3d& b = polytope.vertices[face.loop[i]];
      const Eigen::Vector3d& c = polytope.vertices[face.loop[i + 1]];
      volume += (a - polytope.centroid).dot((b - polytope.centroid).cross(c - polytope.centroid));
    }
  }
  return volume / 6.0;
}

}  // namespace dismantle
