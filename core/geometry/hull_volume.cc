#include "core/geometry/hull_volume.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

#include <Eigen/Geometry>

namespace dismantle {
namespace {

// A triangle of the hull, counter-clockwise seen from outside.
struct Face {
  std::array<int, 3> v{};                       // vertex (point) indices
  std::array<int, 3> nb{};                      // face across edge v[i] -> v[(i + 1) % 3]
  Eigen::Vector3d n = Eigen::Vector3d::Zero();  // outward unit normal
  double d = 0.0;                               // n . x = d on the plane
  std::vector<int> outside;                     // points above this face, not yet added
  bool alive = true;
  int visible_in = -1;  // the iteration that found it visible from the new point
};

struct Hull {
  const std::vector<Eigen::Vector3d>& p;
  std::vector<Face> faces;

  double Height(const Face& f, int i) const { return f.n.dot(p[i]) - f.d; }

  // A face through three points; false if they are (nearly) collinear.
  bool Make(int a, int b, int c, Face* f) const {
    const Eigen::Vector3d cross = (p[b] - p[a]).cross(p[c] - p[a]);
    const double norm = cross.norm();
    if (!(norm > 0.0)) return false;
    f->v = {a, b, c};
    f->n = cross / norm;
    f->d = f->n.dot(p[a]);
    return true;
  }

  // The index of edge (a -> b) in face f, or -1.
  static int EdgeIndex(const Face& f, int a, int b) {
    for (int i = 0; i < 3; ++i) {
      if (f.v[i] == a && f.v[(i + 1) % 3] == b) return i;
    }
    return -1;
  }
};

}  // namespace

std::optional<double> QuickHullVolume(const std::vector<Eigen::Vector3d>& points,
                                      double tolerance) {
  const int count = static_cast<int>(points.size());
  if (count < 4) return std::nullopt;
  for (const Eigen::Vector3d& x : points) {
    if (!x.allFinite()) return std::nullopt;
  }
  // Initial tetrahedron: the farthest pair among the axis extremes, the point farthest from
  // their line, the point farthest from the plane of the three.
  std::array<int, 3> lo{0, 0, 0};
  std::array<int, 3> hi{0, 0, 0};
  for (int i = 1; i < count; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (points[i][k] < points[lo[k]][k]) lo[k] = i;
      if (points[i][k] > points[hi[k]][k]) hi[k] = i;
    }
  }
  int a = lo[0];
  int b = hi[0];
  for (int k = 1; k < 3; ++k) {
    if ((points[hi[k]] - points[lo[k]]).squaredNorm() > (points[b] - points[a]).squaredNorm()) {
      a = lo[k];
      b = hi[k];
    }
  }
  if (!((points[b] - points[a]).norm() > tolerance)) return std::nullopt;
  const Eigen::Vector3d u = (points[b] - points[a]).normalized();
  int c = -1;
  double best = tolerance;
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d w = points[i] - points[a];
    const double dist = (w - w.dot(u) * u).norm();
    if (dist > best) {
      best = dist;
      c = i;
    }
  }
  if (c < 0) return std::nullopt;
  const Eigen::Vector3d normal = (points[b] - points[a]).cross(points[c] - points[a]).normalized();
  int e = -1;
  best = tolerance;
  for (int i = 0; i < count; ++i) {
    const double dist = std::abs(normal.dot(points[i] - points[a]));
    if (dist > best) {
      best = dist;
      e = i;
    }
  }
  if (e < 0) return std::nullopt;
  // Face (a, b, c) must face away from e.
  if (normal.dot(points[e] - points[a]) > 0.0) std::swap(b, c);

  Hull hull{points, {}};
  hull.faces.resize(4);
  const std::array<std::array<int, 3>, 4> tetra = {
      std::array<int, 3>{a, b, c}, {a, e, b}, {b, e, c}, {c, e, a}};
  for (int f = 0; f < 4; ++f) {
    if (!hull.Make(tetra[f][0], tetra[f][1], tetra[f][2], &hull.faces[f])) return std::nullopt;
  }
  // Neighbours of the tetrahedron: the face holding the reversed edge.
  for (int f = 0; f < 4; ++f) {
    for (int i = 0; i < 3; ++i) {
      const int from = hull.faces[f].v[i];
      const int to = hull.faces[f].v[(i + 1) % 3];
      for (int g = 0; g < 4; ++g) {
        if (g != f && Hull::EdgeIndex(hull.faces[g], to, from) >= 0) hull.faces[f].nb[i] = g;
      }
    }
  }
  const Eigen::Vector3d reference = 0.25 * (points[a] + points[b] + points[c] + points[e]);
  for (int i = 0; i < count; ++i) {
    if (i == a || i == b || i == c || i == e) continue;
    for (int f = 0; f < 4; ++f) {
      if (hull.Height(hull.faces[f], i) > tolerance) {
        hull.faces[f].outside.push_back(i);
        break;
      }
    }
  }

  // Faces are only appended, and only new faces receive points: one pass in order visits every
  // face that ever has points above it.
  struct HorizonEdge {
    int from;
    int to;
    int face;  // the face beyond the edge, which stays
  };
  std::vector<int> visible;
  std::vector<int> stack;
  std::vector<HorizonEdge> horizon;
  std::vector<int> orphans;
  int iteration = 0;
  for (size_t f = 0; f < hull.faces.size(); ++f) {
    if (!hull.faces[f].alive || hull.faces[f].outside.empty()) continue;
    if (++iteration > count) return std::nullopt;
    // The farthest point above the face joins the hull.
    int apex = -1;
    double height = -1.0;
    for (int i : hull.faces[f].outside) {
      const double h = hull.Height(hull.faces[f], i);
      if (h > height) {
        height = h;
        apex = i;
      }
    }
    // The faces it sees, grown from this one across edges, and the horizon around them.
    visible.clear();
    horizon.clear();
    stack.assign(1, static_cast<int>(f));
    hull.faces[f].visible_in = iteration;
    while (!stack.empty()) {
      const int g = stack.back();
      stack.pop_back();
      visible.push_back(g);
      for (int i = 0; i < 3; ++i) {
        const int h = hull.faces[g].nb[i];
        if (hull.faces[h].visible_in == iteration) continue;
        if (hull.Height(hull.faces[h], apex) > tolerance) {
          hull.faces[h].visible_in = iteration;
          stack.push_back(h);
        } else {
          horizon.push_back({hull.faces[g].v[i], hull.faces[g].v[(i + 1) % 3], h});
        }
      }
    }
    // A horizon edge whose far face turned visible later is not on the horizon.
    size_t kept = 0;
    for (const HorizonEdge& edge : horizon) {
      if (hull.faces[edge.face].visible_in != iteration) horizon[kept++] = edge;
    }
    horizon.resize(kept);
    // The horizon must be one simple loop: each vertex starts exactly one edge, and following
    // the edges from one comes back after visiting all of them.
    std::vector<std::pair<int, int>> start_of;  // (vertex, horizon edge), sorted by vertex
    start_of.reserve(horizon.size());
    for (size_t k = 0; k < horizon.size(); ++k)
      start_of.emplace_back(horizon[k].from, static_cast<int>(k));
    std::sort(start_of.begin(), start_of.end());
    for (size_t k = 1; k < start_of.size(); ++k) {
      if (start_of[k].first == start_of[k - 1].first) return std::nullopt;
    }
    auto edge_from = [&start_of](int vertex) {
      auto it = std::lower_bound(start_of.begin(), start_of.end(), std::make_pair(vertex, -1));
      return it != start_of.end() && it->first == vertex ? it->second : -1;
    };
    if (horizon.size() < 3) return std::nullopt;
    {
      int k = 0;
      size_t steps = 0;
      do {
        k = edge_from(horizon[k].to);
        if (k < 0 || ++steps > horizon.size()) return std::nullopt;
      } while (k != 0);
      if (steps != horizon.size()) return std::nullopt;
    }
    // The cone of new faces from the apex over the horizon.
    const int first_new = static_cast<int>(hull.faces.size());
    for (const HorizonEdge& edge : horizon) {
      Face face;
      if (!hull.Make(edge.from, edge.to, apex, &face)) return std::nullopt;
      hull.faces.push_back(std::move(face));
    }
    for (size_t k = 0; k < horizon.size(); ++k) {
      const int id = first_new + static_cast<int>(k);
      Face& beyond = hull.faces[horizon[k].face];
      const int j = Hull::EdgeIndex(beyond, horizon[k].to, horizon[k].from);
      if (j < 0) return std::nullopt;
      beyond.nb[j] = id;
      Face& face = hull.faces[id];
      face.nb[0] = horizon[k].face;
      face.nb[1] = first_new + edge_from(horizon[k].to);  // edge to -> apex
      // Edge apex -> from: the new face whose horizon edge ends at `from`.
      face.nb[2] = -1;
    }
    for (size_t k = 0; k < horizon.size(); ++k) {
      const int id = first_new + static_cast<int>(k);
      const int next = hull.faces[id].nb[1];
      hull.faces[next].nb[2] = id;
    }
    // Points above the visible faces go to the first new face they are above; the others are
    // inside the grown hull.
    orphans.clear();
    for (int g : visible) {
      hull.faces[g].alive = false;
      for (int i : hull.faces[g].outside) {
        if (i != apex) orphans.push_back(i);
      }
      std::vector<int>().swap(hull.faces[g].outside);
    }
    for (int i : orphans) {
      for (size_t k = first_new; k < hull.faces.size(); ++k) {
        if (hull.Height(hull.faces[k], i) > tolerance) {
          hull.faces[k].outside.push_back(i);
          break;
        }
      }
    }
  }

  double volume = 0.0;
  for (const Face& face : hull.faces) {
    if (!face.alive) continue;
    const Eigen::Vector3d x = points[face.v[0]] - reference;
    const Eigen::Vector3d y = points[face.v[1]] - reference;
    const Eigen::Vector3d z = points[face.v[2]] - reference;
    volume += x.dot(y.cross(z));
  }
  return volume / 6.0;
}

}  // namespace dismantle
