// Convex hulls (qhull, reentrant C API) and the convex decomposition of non-convex meshes.
//
// The decomposition is a binary space partition of the solid by planes of its own faces: a piece
// is the solid intersected with a convex cell (the half-spaces of the cuts that made it). Its
// boundary is the mesh surface clipped to the cell plus flat caps on the cell planes, so its
// hull is the hull of the clipped surface points and of the cell corners inside the solid. Cells
// are disjoint, hence so are the hulls (each hull stays inside its cell): pieces never overlap,
// and a hull exceeds its piece only by the concavity left inside that piece.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "core/geometry/convex_polytope.h"
#include "core/geometry/hull_volume.h"

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

namespace dismantle {
namespace {

// One qhull run with its memory and a captured error stream. qhull reports errors through
// longjmp inside qh_new_qhull, which turns them into an exit code; nothing throws.
class QhullRun {
 public:
  QhullRun() {
    err_ = open_memstream(&err_text_, &err_size_);
    qh_zero(&qh_, err_);
  }
  ~QhullRun() {
    qh_freeqhull(&qh_, !qh_ALL);
    int curlong = 0;
    int totlong = 0;
    qh_memfreeshort(&qh_, &curlong, &totlong);
    if (err_ != nullptr) std::fclose(err_);
    std::free(err_text_);
  }
  QhullRun(const QhullRun&) = delete;
  QhullRun& operator=(const QhullRun&) = delete;

  // Runs qhull on `coords` (x, y, z triples, kept alive by the caller). Returns the exit code.
  int Run(std::vector<double>* coords, const std::string& options) {
    std::string command = "qhull " + options;
    return qh_new_qhull(&qh_, 3, static_cast<int>(coords->size() / 3), coords->data(), False,
                        command.data(), nullptr, err_);
  }

  std::string ErrorText() {
    if (err_ != nullptr) std::fflush(err_);
    std::string text = err_text_ != nullptr ? std::string(err_text_, err_size_) : std::string();
    if (text.size() > 300) text.resize(300);
    return text;
  }

  qhT* qh() { return &qh_; }

 private:
  qhT qh_;
  FILE* err_ = nullptr;
  char* err_text_ = nullptr;
  size_t err_size_ = 0;
};

std::vector<double> Flatten(const std::vector<Eigen::Vector3d>& points) {
  std::vector<double> coords;
  coords.reserve(points.size() * 3);
  for (const Eigen::Vector3d& p : points) {
    coords.push_back(p.x());
    coords.push_back(p.y());
    coords.push_back(p.z());
  }
  return coords;
}

// Largest bounding-box extent of `points`, or -1 when a coordinate is not finite.
double Extent(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300);
  Eigen::Vector3d hi = -lo;
  for (const Eigen::Vector3d& p : points) {
    if (!p.allFinite()) return -1.0;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return points.empty() ? 0.0 : (hi - lo).maxCoeff();
}

// True if the points span three dimensions by more than `tolerance`.
bool IsFullDimensional(const std::vector<Eigen::Vector3d>& points, double tolerance) {
  const Eigen::Vector3d& a = points[0];
  auto farthest = [&points](auto&& distance) {
    size_t best = 0;
    double best_d = -1.0;
    for (size_t i = 0; i < points.size(); ++i) {
      const double d = distance(points[i]);
      if (d > best_d) {
        best_d = d;
        best = i;
      }
    }
    return std::make_pair(best, best_d);
  };
  const auto [ib, db] = farthest([&a](const Eigen::Vector3d& p) {
    return (p - a).norm();
  });
  if (db <= tolerance) return false;
  const Eigen::Vector3d u = (points[ib] - a).normalized();
  const auto [ic, dc] = farthest([&a, &u](const Eigen::Vector3d& p) {
    const Eigen::Vector3d w = p - a;
    return (w - w.dot(u) * u).norm();
  });
  if (dc <= tolerance) return false;
  const Eigen::Vector3d n = u.cross(points[ic] - a).normalized();
  const auto [id, dd] = farthest([&a, &n](const Eigen::Vector3d& p) {
    return std::abs((p - a).dot(n));
  });
  (void)id;
  return dd > tolerance;
}

// Volume of the convex hull of `points` (full-dimensional input), or 0 if qhull fails.
double HullVolume(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 4) return 0.0;
  std::vector<double> coords = Flatten(points);
  QhullRun run;
  if (run.Run(&coords, "Qt") != 0) return 0.0;
  qh_getarea(run.qh(), run.qh()->facet_list);
  return run.qh()->totvol;
}

}  // namespace

Result<ConvexPolytope> ConvexHull(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 4) {
    return Fail(ErrorCode::kInvalidArgument,
                "a convex hull needs at least 4 points, got " + std::to_string(points.size()));
  }
  const double extent = Extent(points);
  if (extent < 0.0) return Fail(ErrorCode::kInvalidArgument, "hull points must be finite");
  const double tolerance = 1e-9 * extent;
  if (extent == 0.0 || !IsFullDimensional(points, tolerance)) {
    return Fail(ErrorCode::kInvalidArgument, "hull points are coplanar or coincident");
  }
  // Pre-merge facets whose centrums lie within a relative 1e-7 of each other's planes: CAD
  // data in single precision has coplanar faces that differ by that much.
  char merge[64];
  std::snprintf(merge, sizeof(merge), "C-%.3g", std::max(1e-7 * extent, 1e-300));
  std::vector<double> coords = Flatten(points);
  QhullRun run;
  if (const int code = run.Run(&coords, merge); code != 0) {
    return Fail(ErrorCode::kInvalidArgument,
                "qhull failed (" + std::to_string(code) + "): " + run.ErrorText());
  }
  qhT* qh = run.qh();

  // Collect each facet's vertex loop (qhull orders 3-d facet vertices along the ridges).
  std::vector<std::vector<int>> loops;
  std::vector<Eigen::Vector3d> normals;
  facetT* facet = nullptr;
  FORALLfacets {
    if (facet->upperdelaunay) continue;
    setT* vertices = qh_facet3vertex(qh, facet);
    std::vector<int> loop;
    vertexT* vertex = nullptr;
    vertexT** vertexp = nullptr;
    FOREACHvertex_(vertices) {
      loop.push_back(qh_pointid(qh, vertex->point));
    }
    qh_settempfree(qh, &vertices);
    loops.push_back(std::move(loop));
    normals.emplace_back(facet->normal[0], facet->normal[1], facet->normal[2]);
  }

  // A hull vertex is a corner of at least three faces; points qhull kept on an edge (two
  // faces) are dropped from the loops.
  std::vector<int> face_count(points.size(), 0);
  for (const std::vector<int>& loop : loops) {
    for (int id : loop)
      ++face_count[id];
  }
  std::vector<int> remap(points.size(), -1);
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::vector<int>> faces;
  for (size_t f = 0; f < loops.size(); ++f) {
    std::vector<int> loop;
    for (int id : loops[f]) {
      if (face_count[id] >= 3) loop.push_back(id);
    }
    if (loop.size() < 3) continue;
    // Orient counter-clockwise seen from outside (along qhull's outward normal).
    Eigen::Vector3d newell = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < loop.size(); ++i) {
      newell += points[loop[i]].cross(points[loop[(i + 1) % loop.size()]]);
    }
    if (newell.dot(normals[f]) < 0.0) std::reverse(loop.begin(), loop.end());
    for (int& id : loop) {
      if (remap[id] < 0) {
        remap[id] = static_cast<int>(vertices.size());
        vertices.push_back(points[id]);
      }
      id = remap[id];
    }
    faces.push_back(std::move(loop));
  }
  if (faces.size() < 4) {
    return Fail(ErrorCode::kInvalidArgument, "hull points are nearly coplanar");
  }
  return MakePolytope(std::move(vertices), std::move(faces));
}

namespace {

// A half-space n . x <= d.
struct Plane {
  Eigen::Vector3d n;
  double d = 0.0;
};

// A piece of the solid as polygons in a flat array: the mesh surface clipped to the piece's
// convex cell ("real" polygons, tri >= 0) and its caps on the cell planes ("virtual" polygons,
// tri < 0). A cap is stored as a fan of signed triangles from a point of its plane over the
// cap's boundary edges; the fan is exact for the volume and stays exact when clipped again,
// but its vertices may lie outside the cap, so only real polygons give points.
struct Piece {
  std::vector<Plane> cell;
  std::vector<int> tri;       // source triangle of each polygon, -1 for cap fans
  std::vector<int> start{0};  // polygon k is pts[start[k] .. start[k+1])
  std::vector<Eigen::Vector3d> pts;
  std::vector<Eigen::Vector3d> unique;   // distinct vertices of the real polygons
  std::vector<Eigen::Vector3d> corners;  // cell corners inside the solid (no surface there)
  ConvexPolytope hull;                   // hull of unique + corners
  std::vector<int> hull_face;  // per point of unique + corners: a hull face it lies on, or -1
  double volume = 0.0;
  double hull_volume = 0.0;
  double concavity = 0.0;
  bool done = false;

  void Add(int source, const Eigen::Vector3d* p, int count) {
    tri.push_back(source);
    pts.insert(pts.end(), p, p + count);
    start.push_back(static_cast<int>(pts.size()));
  }
};

// What the decomposition knows about the source mesh.
struct MeshInfo {
  const TriangleMesh* mesh = nullptr;
  std::vector<Eigen::Vector3d> normal;  // unit normal per triangle (zero if degenerate)
  std::vector<double> area;
  std::vector<int> group;     // candidate plane group per triangle, or -1
  std::vector<Plane> groups;  // candidate cut planes (faces next to concave edges)
  double eps = 0.0;           // "on the plane" distance
  double min_cut = 0.0;       // a cut must leave material beyond this on both sides
};

// Clips the polygon `in` to n . x <= d (points within eps count as inside) and appends it to
// `out`, with a flag per output point telling whether it lies on the plane.
void ClipPolygon(const Eigen::Vector3d* in, int count, const Plane& plane, double eps,
                 std::vector<Eigen::Vector3d>* out, std::vector<char>* on) {
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d& a = in[i];
    const Eigen::Vector3d& b = in[(i + 1) % count];
    const double sa = plane.n.dot(a) - plane.d;
    const double sb = plane.n.dot(b) - plane.d;
    if (sa <= eps) {
      out->push_back(a);
      on->push_back(sa >= -eps);
    }
    if ((sa < -eps && sb > eps) || (sa > eps && sb < -eps)) {
      // Canonical endpoint order: both polygons sharing the edge get the same point.
      const bool swap =
          std::lexicographical_compare(b.data(), b.data() + 3, a.data(), a.data() + 3);
      const Eigen::Vector3d& p = swap ? b : a;
      const Eigen::Vector3d& q = swap ? a : b;
      const double sp = swap ? sb : sa;
      const double sq = swap ? sa : sb;
      out->push_back(p + (sp / (sp - sq)) * (q - p));
      on->push_back(1);
    }
  }
}

// Inline (the sort of every piece's points calls it millions of times).
inline bool LexLess(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  if (a.x() != b.x()) return a.x() < b.x();
  if (a.y() != b.y()) return a.y() < b.y();
  return a.z() < b.z();
}

// Fills the distinct real points and the exact volume of the piece.
void FinishPoints(Piece* piece) {
  piece->unique.clear();
  piece->volume = 0.0;
  for (size_t k = 0; k + 1 < piece->start.size(); ++k) {
    const int begin = piece->start[k];
    const int end = piece->start[k + 1];
    for (int i = begin + 1; i + 1 < end; ++i) {
      piece->volume += piece->pts[begin].dot(piece->pts[i].cross(piece->pts[i + 1])) / 6.0;
    }
    if (piece->tri[k] >= 0) {
      piece->unique.insert(piece->unique.end(), piece->pts.begin() + begin,
                           piece->pts.begin() + end);
    }
  }
  std::sort(piece->unique.begin(), piece->unique.end(),
            [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
              return LexLess(a, b);
            });
  piece->unique.erase(std::unique(piece->unique.begin(), piece->unique.end()), piece->unique.end());
}

// Generalised winding number of the mesh at `p`: 1 inside a closed mesh, 0 outside, and a
// fraction on the surface itself (1/2 on a face, 7/8 in the inner corner of a pocket).
double WindingNumber(const TriangleMesh& mesh, const Eigen::Vector3d& p) {
  double total = 0.0;
  for (const std::array<int, 3>& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]] - p;
    const Eigen::Vector3d b = mesh.vertices[t[1]] - p;
    const Eigen::Vector3d c = mesh.vertices[t[2]] - p;
    const double la = a.norm();
    const double lb = b.norm();
    const double lc = c.norm();
    const double det = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    total += 2.0 * std::atan2(det, den);
  }
  return total / (4.0 * M_PI);
}

// Splits `piece` by `plane` into the part below (n . x <= d) and the part above, capping both.
void Split(const Piece& piece, const Plane& plane, const MeshInfo& info, Piece* below,
           Piece* above) {
  const Plane flipped{-plane.n, -plane.d};
  std::vector<Eigen::Vector3d> scratch;
  std::vector<char> on;
  // Directed boundary edges each side leaves on the plane; the cap runs along them reversed.
  std::array<std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>>, 2> chain;
  for (size_t k = 0; k + 1 < piece.start.size(); ++k) {
    const int begin = piece.start[k];
    const int count = piece.start[k + 1] - begin;
    bool neg = false;
    bool pos = false;
    for (int i = 0; i < count; ++i) {
      const double s = plane.n.dot(piece.pts[begin + i]) - plane.d;
      neg = neg || s < -info.eps;
      pos = pos || s > info.eps;
    }
    if (!neg && !pos) {
      // A face lying in the cut plane bounds the material behind its normal.
      Eigen::Vector3d normal = Eigen::Vector3d::Zero();
      if (piece.tri[k] >= 0) {
        normal = info.normal[piece.tri[k]];
      } else {
        for (int i = 0; i < count; ++i) {
          normal += piece.pts[begin + i].cross(piece.pts[begin + (i + 1) % count]);
        }
      }
      (normal.dot(plane.n) >= 0.0 ? neg : pos) = true;
    }
    for (int side = 0; side < 2; ++side) {
      if (side == 0 ? !neg : !pos) continue;
      scratch.clear();
      on.clear();
      ClipPolygon(&piece.pts[begin], count, side == 0 ? plane : flipped, info.eps, &scratch, &on);
      const int n = static_cast<int>(scratch.size());
      if (n < 3) continue;
      (side == 0 ? below : above)->Add(piece.tri[k], scratch.data(), n);
      for (int i = 0; i < n; ++i) {
        if (on[i] && on[(i + 1) % n]) chain[side].emplace_back(scratch[i], scratch[(i + 1) % n]);
      }
    }
  }
  for (int side = 0; side < 2; ++side) {
    Piece* out = side == 0 ? below : above;
    if (chain[side].empty()) continue;
    const Eigen::Vector3d apex = chain[side][0].first;
    for (const auto& [a, b] : chain[side]) {
      if (a == apex || b == apex) continue;
      const Eigen::Vector3d fan[3] = {apex, b, a};
      out->Add(-1, fan, 3);
    }
  }
  below->cell = piece.cell;
  below->cell.push_back(plane);
  above->cell = piece.cell;
  above->cell.push_back(flipped);
  // Corners: the parent's on each side, and the new plane's meetings with two old planes.
  for (const Eigen::Vector3d& x : piece.corners) {
    const double s = plane.n.dot(x) - plane.d;
    if (s <= info.eps) below->corners.push_back(x);
    if (s >= -info.eps) above->corners.push_back(x);
  }
  auto inside = [&info](const std::vector<Plane>& cell, const Eigen::Vector3d& x) {
    for (const Plane& h : cell) {
      if (h.n.dot(x) - h.d > info.eps) return false;
    }
    return true;
  };
  for (size_t i = 0; i < piece.cell.size(); ++i) {
    for (size_t j = i + 1; j < piece.cell.size(); ++j) {
      Eigen::Matrix3d a;
      a.row(0) = plane.n;
      a.row(1) = piece.cell[i].n;
      a.row(2) = piece.cell[j].n;
      if (std::abs(a.determinant()) < 1e-9) continue;
      const Eigen::Vector3d x =
          a.partialPivLu().solve(Eigen::Vector3d(plane.d, piece.cell[i].d, piece.cell[j].d));
      const bool in_below = inside(below->cell, x);
      const bool in_above = inside(above->cell, x);
      // Inside is exactly 1; points on the surface give fractions (and noise at edges), and
      // are corners of real polygons anyway.
      if ((!in_below && !in_above) || std::abs(WindingNumber(*info.mesh, x) - 1.0) > 1e-4) {
        continue;
      }
      if (in_below) below->corners.push_back(x);
      if (in_above) above->corners.push_back(x);
    }
  }
}

// Keeps the corners of the 2-d convex hull of `points`, which lie in a plane of normal `n`
// (Andrew's monotone chain on the points projected to the plane; collinear points dropped).
void PlanarHullCorners(const Eigen::Vector3d& n, std::vector<Eigen::Vector3d>* points) {
  if (points->size() <= 3) return;
  const Eigen::Vector3d u = n.unitOrthogonal();
  const Eigen::Vector3d v = n.cross(u);
  struct Projected {
    double x;
    double y;
    int index;
  };
  std::vector<Projected> q;
  q.reserve(points->size());
  for (size_t i = 0; i < points->size(); ++i) {
    const Eigen::Vector3d& p = (*points)[i];
    q.push_back({u.dot(p), v.dot(p), static_cast<int>(i)});
  }
  std::sort(q.begin(), q.end(), [](const Projected& a, const Projected& b) {
    return a.x < b.x || (a.x == b.x && (a.y < b.y || (a.y == b.y && a.index < b.index)));
  });
  auto turn = [](const Projected& o, const Projected& a, const Projected& b) {
    return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
  };
  std::vector<Projected> chain(2 * q.size());
  size_t k = 0;
  for (size_t i = 0; i < q.size(); ++i) {
    while (k >= 2 && turn(chain[k - 2], chain[k - 1], q[i]) <= 0.0)
      --k;
    chain[k++] = q[i];
  }
  for (size_t i = q.size() - 1, lower = k + 1; i-- > 0;) {
    while (k >= lower && turn(chain[k - 2], chain[k - 1], q[i]) <= 0.0)
      --k;
    chain[k++] = q[i];
  }
  std::vector<Eigen::Vector3d> corners;
  corners.reserve(k);
  for (size_t i = 0; i + 1 < k; ++i)
    corners.push_back((*points)[chain[i].index]);
  *points = std::move(corners);
}

// Summed hull volume of the two sides of `plane` (real points plus edge crossings).
double SplitCost(const Piece& piece, const Plane& plane, const MeshInfo& info) {
  // Only the corners of each side's hull count, and most points are not corners: the points
  // lying on a face of the piece's hull (a supporting plane of both sides' hulls too) count only
  // when they are corners of their own 2-d hull in that face, and so do the points on the cut
  // plane with the surface's crossings. The rest of a finely tessellated planar face would only
  // cost qhull time (it merges them back into one facet).
  std::array<std::vector<Eigen::Vector3d>, 2> side;
  std::array<std::map<int, std::vector<Eigen::Vector3d>>, 2> on_face;
  std::vector<Eigen::Vector3d> cap;
  size_t index = 0;
  for (const auto* points : {&piece.unique, &piece.corners}) {
    for (const Eigen::Vector3d& p : *points) {
      const int face = piece.hull_face[index++];
      const double s = plane.n.dot(p) - plane.d;
      if (std::abs(s) <= info.eps) {
        cap.push_back(p);
        continue;
      }
      const int k = s < 0.0 ? 0 : 1;
      if (face < 0) {
        side[k].push_back(p);
      } else {
        on_face[k][face].push_back(p);
      }
    }
  }
  for (size_t k = 0; k + 1 < piece.start.size(); ++k) {
    if (piece.tri[k] < 0) continue;
    const int begin = piece.start[k];
    const int count = piece.start[k + 1] - begin;
    for (int i = 0; i < count; ++i) {
      const Eigen::Vector3d& a = piece.pts[begin + i];
      const Eigen::Vector3d& b = piece.pts[begin + (i + 1) % count];
      const double sa = plane.n.dot(a) - plane.d;
      const double sb = plane.n.dot(b) - plane.d;
      if ((sa < -info.eps && sb > info.eps) || (sa > info.eps && sb < -info.eps)) {
        cap.push_back(a + (sa / (sa - sb)) * (b - a));
      }
    }
  }
  PlanarHullCorners(plane.n, &cap);
  double cost = 0.0;
  for (int k = 0; k < 2; ++k) {
    for (auto& [face, points] : on_face[k]) {
      PlanarHullCorners(piece.hull.faces[face].normal, &points);
      side[k].insert(side[k].end(), points.begin(), points.end());
    }
    side[k].insert(side[k].end(), cap.begin(), cap.end());
    std::optional<double> volume = QuickHullVolume(side[k], 0.1 * info.eps);
    cost += volume ? *volume : HullVolume(side[k]);
  }
  return cost;
}

// Deepest point of the piece's surface below its hull: vertices and polygon centroids. Also
// notes, for each vertex and corner, a hull face whose plane it lies on (within eps).
double Concavity(Piece* piece, const ConvexPolytope& hull, double eps, const CancelToken& cancel) {
  double worst = 0.0;
  // Points times hull faces: seconds on a piece of 48k triangles, so the token is polled.
  constexpr size_t kPollEvery = 1024;
  size_t visited = 0;
  auto stop = [&] {
    return ++visited % kPollEvery == 0 && cancel.cancelled();
  };
  auto visit = [&hull, eps, &worst](const Eigen::Vector3d& p) {
    double d = 1e300;
    for (size_t f = 0; f < hull.faces.size(); ++f) {
      d = std::min(d, hull.faces[f].offset - hull.faces[f].normal.dot(p));
      // On the hull's surface: it adds nothing to the concavity.
      if (d <= eps) return static_cast<int>(f);
    }
    worst = std::max(worst, d);
    return -1;
  };
  piece->hull_face.clear();
  for (const auto* points : {&piece->unique, &piece->corners}) {
    for (const Eigen::Vector3d& p : *points) {
      if (stop()) return worst;
      piece->hull_face.push_back(visit(p));
    }
  }
  for (size_t k = 0; k + 1 < piece->start.size(); ++k) {
    if (piece->tri[k] < 0) continue;
    if (stop()) return worst;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int i = piece->start[k]; i < piece->start[k + 1]; ++i)
      c += piece->pts[i];
    c /= static_cast<double>(piece->start[k + 1] - piece->start[k]);
    visit(c);
  }
  return worst;
}

// Computes the volume, hull volume and concavity of a fresh piece. False if it is degenerate
// or `cancel` fired (the caller tells which).
bool Measure(Piece* piece, double eps, const CancelToken& cancel) {
  FinishPoints(piece);
  std::vector<Eigen::Vector3d> points = piece->unique;
  points.insert(points.end(), piece->corners.begin(), piece->corners.end());
  Result<ConvexPolytope> hull = ConvexHull(points);
  if (!hull || cancel.cancelled()) return false;
  piece->hull_volume = PolytopeVolume(*hull);
  piece->concavity = Concavity(piece, *hull, eps, cancel);
  if (cancel.cancelled()) return false;
  piece->hull = std::move(*hull);
  return true;
}

MeshInfo Analyze(const TriangleMesh& mesh, double diagonal) {
  MeshInfo info;
  info.mesh = &mesh;
  info.eps = std::max(1e-6 * diagonal, 1e-12);
  info.min_cut = 1e-4 * diagonal;
  const size_t n = mesh.triangles.size();
  info.normal.assign(n, Eigen::Vector3d::Zero());
  info.area.assign(n, 0.0);
  info.group.assign(n, -1);
  for (size_t t = 0; t < n; ++t) {
    const auto& tri = mesh.triangles[t];
    const Eigen::Vector3d c = (mesh.vertices[tri[1]] - mesh.vertices[tri[0]])
                                  .cross(mesh.vertices[tri[2]] - mesh.vertices[tri[0]]);
    info.area[t] = 0.5 * c.norm();
    if (c.norm() > 0.0) info.normal[t] = c.normalized();
  }
  // Concave edges: the far vertex of one triangle lies in front of the other's plane.
  std::map<std::pair<int, int>, std::vector<int>> edges;
  for (size_t t = 0; t < n; ++t) {
    for (int e = 0; e < 3; ++e) {
      const int a = mesh.triangles[t][e];
      const int b = mesh.triangles[t][(e + 1) % 3];
      edges[{std::min(a, b), std::max(a, b)}].push_back(static_cast<int>(t));
    }
  }
  std::vector<char> concave(n, 0);
  for (const auto& [key, tris] : edges) {
    if (tris.size() != 2) continue;
    const int t1 = tris[0];
    const int t2 = tris[1];
    if (info.area[t1] == 0.0 || info.area[t2] == 0.0) continue;
    if (info.normal[t1].dot(info.normal[t2]) > 1.0 - 1e-9) continue;
    int far2 = 0;
    for (int v : mesh.triangles[t2]) {
      if (v != key.first && v != key.second) far2 = v;
    }
    const double s = info.normal[t1].dot(mesh.vertices[far2] - mesh.vertices[key.first]);
    if (s > info.eps) concave[t1] = concave[t2] = 1;
  }
  // Group the triangles next to concave edges by plane, together with their coplanar peers.
  auto key_of = [&info](const Eigen::Vector3d& nrm, double d) {
    const double q = 1e-5;
    return std::array<long long, 4>{std::llround(nrm.x() / q), std::llround(nrm.y() / q),
                                    std::llround(nrm.z() / q), std::llround(d / (4 * info.eps))};
  };
  std::map<std::array<long long, 4>, int> group_of;
  for (size_t t = 0; t < n; ++t) {
    if (!concave[t]) continue;
    const Eigen::Vector3d& nrm = info.normal[t];
    const double d = nrm.dot(mesh.vertices[mesh.triangles[t][0]]);
    if (group_of.emplace(key_of(nrm, d), static_cast<int>(info.groups.size())).second) {
      info.groups.push_back(Plane{nrm, d});
    }
  }
  for (size_t t = 0; t < n; ++t) {
    if (info.area[t] == 0.0) continue;
    const Eigen::Vector3d& nrm = info.normal[t];
    const double d = nrm.dot(mesh.vertices[mesh.triangles[t][0]]);
    auto it = group_of.find(key_of(nrm, d));
    if (it != group_of.end()) info.group[t] = it->second;
  }
  return info;
}

// Splits `piece` by the best candidate plane. False if no candidate separates material.
bool SplitBest(const Piece& piece, const MeshInfo& info, const CancelToken& cancel, Piece* below,
               Piece* above) {
  // Rank the candidate planes by the area of this piece's surface lying in them.
  std::map<int, double> local_area;
  for (size_t k = 0; k < piece.tri.size(); ++k) {
    if (piece.tri[k] < 0) continue;
    const int g = info.group[piece.tri[k]];
    if (g >= 0) local_area[g] += info.area[piece.tri[k]];
  }
  std::vector<std::pair<double, int>> ranked;
  for (const auto& [g, a] : local_area) {
    const Plane& plane = info.groups[g];
    bool neg = false;
    bool pos = false;
    for (const auto* points : {&piece.unique, &piece.corners}) {
      for (const Eigen::Vector3d& p : *points) {
        const double s = plane.n.dot(p) - plane.d;
        neg = neg || s < -info.min_cut;
        pos = pos || s > info.min_cut;
      }
    }
    if (neg && pos) ranked.emplace_back(-a, g);
  }
  std::sort(ranked.begin(), ranked.end());
  constexpr size_t kCandidates = 8;
  if (ranked.size() > kCandidates) ranked.resize(kCandidates);
  int best = -1;
  double best_cost = 1e300;
  for (const auto& [neg_area, g] : ranked) {
    (void)neg_area;
    if (cancel.cancelled()) return false;  // the caller sees the token
    const double cost = SplitCost(piece, info.groups[g], info);
    if (cost > 0.0 && cost < best_cost * (1.0 - 1e-9)) {
      best_cost = cost;
      best = g;
    }
  }
  if (best < 0) return false;
  Split(piece, info.groups[best], info, below, above);
  return below->tri.size() > 0 && above->tri.size() > 0;
}

}  // namespace

Result<std::vector<ConvexPolytope>> DecomposeConvex(const TriangleMesh& mesh,
                                                    const DecompositionOptions& options,
                                                    const CancelToken& cancel) {
  auto cancelled = [] {
    return Fail(ErrorCode::kCancelled, "cancelled while decomposing a mesh");
  };
  if (mesh.triangles.size() < 4) {
    return Fail(ErrorCode::kInvalidArgument, "a solid mesh needs at least 4 triangles");
  }
  for (const auto& t : mesh.triangles) {
    for (int v : t) {
      if (v < 0 || v >= static_cast<int>(mesh.vertices.size())) {
        return Fail(ErrorCode::kInvalidArgument, "triangle index out of range");
      }
    }
  }
  if (cancel.cancelled()) return cancelled();
  Result<ConvexPolytope> hull = ConvexHull(mesh.vertices);
  if (!hull) return tl::unexpected(hull.error());
  if (cancel.cancelled()) return cancelled();
  // Signed volume of the solid from its triangles, about the hull centroid.
  double volume = 0.0;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]] - hull->centroid;
    const Eigen::Vector3d b = mesh.vertices[t[1]] - hull->centroid;
    const Eigen::Vector3d c = mesh.vertices[t[2]] - hull->centroid;
    volume += a.dot(b.cross(c)) / 6.0;
  }
  if (!(volume > 0.0)) {
    return Fail(ErrorCode::kInvalidArgument,
                "mesh encloses no positive volume (open or inward-facing)");
  }
  const double hull_volume = PolytopeVolume(*hull);
  if (hull_volume - volume <= options.convexity_tolerance * volume) {
    return std::vector<ConvexPolytope>{std::move(*hull)};
  }

  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300);
  Eigen::Vector3d hi = -lo;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  const double diagonal = (hi - lo).norm();
  const MeshInfo info = Analyze(mesh, diagonal);
  if (cancel.cancelled()) return cancelled();
  const double max_concavity = options.max_concavity * diagonal;
  const size_t max_pieces = static_cast<size_t>(std::max(options.max_pieces, 1));
  // How far a piece is from done: its deepest concavity, and its hull's excess volume against
  // a quarter of the whole mesh's allowance (> 1 means split further). The volume allowance is
  // absolute so that slivers, whose relative excess is large but harmless, are left alone.
  const double excess_allowance = std::max(0.25 * options.convexity_tolerance * volume, 1e-300);
  auto badness = [&](const Piece& piece) {
    return std::max(piece.concavity / std::max(max_concavity, 1e-300),
                    (piece.hull_volume - piece.volume) / excess_allowance);
  };

  std::vector<Piece> pieces(1);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    if (info.area[t] == 0.0) continue;
    const Eigen::Vector3d tri[3] = {mesh.vertices[mesh.triangles[t][0]],
                                    mesh.vertices[mesh.triangles[t][1]],
                                    mesh.vertices[mesh.triangles[t][2]]};
    pieces[0].Add(static_cast<int>(t), tri, 3);
  }
  if (!Measure(&pieces[0], info.eps, cancel)) {
    if (cancel.cancelled()) return cancelled();
    return Fail(ErrorCode::kInternal, "cannot measure the mesh hull");
  }

  // Split the worst piece until all are convex within tolerance or the budget is spent.
  while (pieces.size() < max_pieces) {
    if (cancel.cancelled()) return cancelled();
    int worst = -1;
    double worst_badness = 1.0;
    for (size_t i = 0; i < pieces.size(); ++i) {
      if (pieces[i].done) continue;
      const double b = badness(pieces[i]);
      if (b <= 1.0) {
        pieces[i].done = true;
      } else if (b > worst_badness) {
        worst_badness = b;
        worst = static_cast<int>(i);
      }
    }
    if (worst < 0) break;
    Piece below;
    Piece above;
    if (!SplitBest(pieces[worst], info, cancel, &below, &above) || cancel.cancelled() ||
        !Measure(&below, info.eps, cancel) || !Measure(&above, info.eps, cancel)) {
      if (cancel.cancelled()) return cancelled();
      pieces[worst].done = true;
      continue;
    }
    pieces[worst] = std::move(below);
    pieces.push_back(std::move(above));
  }

  std::vector<ConvexPolytope> out;
  // Every piece was measured, so its hull is at hand.
  for (Piece& piece : pieces)
    out.push_back(std::move(piece.hull));
  if (out.empty()) return Fail(ErrorCode::kInternal, "convex decomposition produced no piece");
  return out;
}

}  // namespace dismantle
