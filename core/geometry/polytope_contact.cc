#include "core/geometry/polytope_contact.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <map>
#include <utility>

namespace dismantle {
namespace {

using Eigen::Vector3d;

constexpr double kParallel = 1e-6;
// Minkowski facets of near-parallel edge pairs (not tested) are slivers under this fraction of
// the pieces' radii wide.
constexpr double kSliver = 2e-6;
// Floor on a contact polygon's total weight (in points of kMinWeight) so that a corner or a short
// edge still carries load. It applies to the polygon as a whole: a floor per point made the force
// jump whenever a clip split a loaded corner into two points (0.33 -> 2 x 0.25), which flush
// edges (a Jenga level's ends, a wall's joints) do at every rounding-level move.
constexpr double kMinWeight = 0.25;
// Slop of the clipping planes, m: points within it count as on the plane.
constexpr double kClipSlop = 1e-12;

// The hint of a pair that `axis` (or face `index` of A or B) separated: no depth bound.
SatHint SeparatedBy(SatHint::Kind kind, int index, const Vector3d& axis) {
  SatHint hint;
  hint.kind = kind;
  hint.index = index;
  hint.axis = axis;
  return hint;
}

double MinDot(const std::vector<Vector3d>& pts, const Vector3d& n) {
  double m = std::numeric_limits<double>::infinity();
  for (const Vector3d& p : pts)
    m = std::min(m, n.dot(p));
  return m;
}

double MaxDot(const std::vector<Vector3d>& pts, const Vector3d& n) {
  double m = -std::numeric_limits<double>::infinity();
  for (const Vector3d& p : pts)
    m = std::max(m, n.dot(p));
  return m;
}

// Keeps the part of `poly` with n.x <= d + kClipSlop (Sutherland-Hodgman, one plane). Points are
// classified against the plane moved out by the slop and cut at that same plane, so that a cut
// always lies on its edge. (Classifying with the slop but cutting at the plane itself put
// t = da / (da - db) outside [0, 1] whenever an endpoint lay within the slop, metres away for an
// edge nearly parallel to the plane: a flush edge gave points far outside both bodies.)
void ClipPolygon(const std::vector<Vector3d>& poly, const Vector3d& n, double d,
                 std::vector<Vector3d>* out) {
  out->clear();
  const size_t count = poly.size();
  if (count == 0) return;
  for (size_t i = 0; i < count; ++i) {
    const Vector3d& a = poly[i];
    const Vector3d& b = poly[(i + 1) % count];
    const double da = n.dot(a) - d - kClipSlop;
    const double db = n.dot(b) - d - kClipSlop;
    const bool a_in = da <= 0.0;
    const bool b_in = db <= 0.0;
    if (a_in) out->push_back(a);
    if (a_in != b_in) {
      const double t = da / (da - db);
      out->push_back(a + t * (b - a));
    }
  }
}

// Removes consecutive near-duplicates (including last vs first).
void Dedupe(std::vector<Vector3d>* poly, double eps) {
  std::vector<Vector3d> kept;
  kept.reserve(poly->size());
  for (const Vector3d& p : *poly) {
    if (kept.empty() || (p - kept.back()).squaredNorm() > eps * eps) kept.push_back(p);
  }
  while (kept.size() > 1 && (kept.front() - kept.back()).squaredNorm() <= eps * eps) {
    kept.pop_back();
  }
  poly->swap(kept);
}

// Removes vertices within `eps` of the segment between their neighbours. A clip plane nearly
// parallel to an edge cuts it anywhere along its length on a rounding-level move, and a vertex in
// the middle of an edge moves the boundary-length weights (hence the moment) along the edge.
void DropCollinear(std::vector<Vector3d>* poly, double eps) {
  bool removed = true;
  while (removed && poly->size() > 3) {
    removed = false;
    const size_t count = poly->size();
    for (size_t k = 0; k < count; ++k) {
      const Vector3d& a = (*poly)[(k + count - 1) % count];
      const Vector3d& b = (*poly)[(k + 1) % count];
      const Vector3d ab = b - a;
      const double len2 = ab.squaredNorm();
      if (len2 <= 0.0) continue;
      const Vector3d ap = (*poly)[k] - a;
      const double along = ap.dot(ab);
      if (along <= 0.0 || along >= len2) continue;
      if (ap.cross(ab).squaredNorm() <= eps * eps * len2) {
        poly->erase(poly->begin() + static_cast<std::ptrdiff_t>(k));
        removed = true;
        break;
      }
    }
  }
}

// Closest points between segments p0-p1 and q0-q1.
void ClosestSegmentPoints(const Vector3d& p0, const Vector3d& p1, const Vector3d& q0,
                          const Vector3d& q1, Vector3d* cp, Vector3d* cq) {
  const Vector3d d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0.0, t = 0.0;
  if (a <= 1e-24 && e <= 1e-24) {
    *cp = p0;
    *cq = q0;
    return;
  }
  if (a <= 1e-24) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= 1e-24) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;
      s = denom > 1e-24 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  *cp = p0 + s * d1;
  *cq = q0 + t * d2;
}

// Face contact: clips B's incident face against A's reference face `ref`, normal n (A to B).
// When `flip` is set the roles are swapped (reference on B) and normals are negated.
void FaceContact(const WorldPolytope& ref_poly, int ref, const WorldPolytope& inc_poly, bool flip,
                 double tolerance, double reference_length, std::vector<ContactPoint>* out) {
  const Vector3d& n = ref_poly.normals[ref];
  const double offset = ref_poly.offsets[ref];
  // Incident face: most anti-parallel to the reference normal.
  int inc = 0;
  double best = std::numeric_limits<double>::infinity();
  for (size_t j = 0; j < inc_poly.normals.size(); ++j) {
    const double d = inc_poly.normals[j].dot(n);
    if (d < best) {
      best = d;
      inc = static_cast<int>(j);
    }
  }
  std::vector<Vector3d> poly, tmp;
  for (int vi : inc_poly.local->faces[inc].loop)
    poly.push_back(inc_poly.vertices[vi]);
  const std::vector<int>& loop = ref_poly.local->faces[ref].loop;
  for (size_t k = 0; k < loop.size() && !poly.empty(); ++k) {
    const Vector3d& a = ref_poly.vertices[loop[k]];
    const Vector3d& b = ref_poly.vertices[loop[(k + 1) % loop.size()]];
    const Vector3d side = (b - a).cross(n);
    const double len = side.norm();
    if (len <= 0.0) continue;
    const Vector3d m = side / len;
    ClipPolygon(poly, m, m.dot(a), &tmp);
    poly.swap(tmp);
  }
  // Keep the part deeper than the tolerance below the reference plane.
  ClipPolygon(poly, n, offset - tolerance, &tmp);
  poly.swap(tmp);
  const double eps = 1e-9 * std::max(reference_length, 1e-6);
  Dedupe(&poly, eps);
  DropCollinear(&poly, eps);
  const size_t count = poly.size();
  if (count == 0) return;
  // Each point gets its share of the boundary (half of each adjacent edge); the polygon's total
  // is its perimeter over the reference length, at least two kMinWeight. Splitting a vertex into
  // two close ones then changes no weight sum, so the force stays continuous.
  //
  // The loads are those of a pressure linear along each edge (the depth is linear in the plane):
  // an edge of length l between depths d0 and d1 gives l (2 d0 + d1) / 6 to its first end and
  // l (d0 + 2 d1) / 6 to its second, so its force and moment are exact. A vertex on an edge
  // (a clip plane flush with a face, as where Jenga blocks meet end to end) then changes
  // neither; with loads weight x depth, its appearing and vanishing on rounding moved the centre
  // of pressure by half a millimetre and stalled the Newton iteration.
  double perimeter = 0.0;
  std::vector<double> length(count), depth(count);
  for (size_t k = 0; k < count; ++k) {
    length[k] = (poly[(k + 1) % count] - poly[k]).norm();  // edge k runs from k to k + 1
    perimeter += length[k];
    depth[k] = offset - n.dot(poly[k]);
  }
  const double total = std::max(perimeter / reference_length, 2.0 * kMinWeight);
  const double scale = perimeter > 0.0 ? total / perimeter : 0.0;
  for (size_t k = 0; k < count; ++k) {
    const size_t prev = (k + count - 1) % count, next = (k + 1) % count;
    const double dk = std::max(0.0, depth[k] - tolerance);
    ContactPoint c;
    c.point = poly[k] + 0.5 * depth[k] * n;
    c.normal = flip ? Vector3d(-n) : n;
    c.depth = depth[k];
    if (count > 1 && perimeter > 0.0) {
      const double dp = std::max(0.0, depth[prev] - tolerance);
      const double dn = std::max(0.0, depth[next] - tolerance);
      c.weight = scale * 0.5 * (length[prev] + length[k]);
      c.load = scale * (length[prev] * (2.0 * dk + dp) + length[k] * (2.0 * dk + dn)) / 6.0;
    } else {
      c.weight = total;
      c.load = total * dk;
    }
    out->push_back(c);
  }
}

}  // namespace

std::vector<PolytopeEdge> EdgeAdjacency(const ConvexPolytope& polytope) {
  std::map<std::pair<int, int>, std::pair<int, int>> faces_of;  // edge -> (face, face)
  for (size_t f = 0; f < polytope.faces.size(); ++f) {
    const std::vector<int>& loop = polytope.faces[f].loop;
    for (size_t k = 0; k < loop.size(); ++k) {
      const int a = loop[k], b = loop[(k + 1) % loop.size()];
      auto key = std::make_pair(std::min(a, b), std::max(a, b));
      auto it = faces_of.find(key);
      if (it == faces_of.end()) {
        faces_of.emplace(key, std::make_pair(static_cast<int>(f), -1));
      } else {
        it->second.second = static_cast<int>(f);
      }
    }
  }
  std::vector<PolytopeEdge> edges;
  for (const auto& [key, faces] : faces_of) {
    if (faces.second < 0) continue;
    edges.push_back(PolytopeEdge{key.first, key.second, faces.first, faces.second});
  }
  return edges;
}

void PoseWorldPolytope(const ConvexPolytope& local, const std::vector<PolytopeEdge>& edges,
                       const Eigen::Matrix3d& R, const Vector3d& p, WorldPolytope* out) {
  out->local = &local;
  out->vertices.resize(local.vertices.size());
  for (size_t i = 0; i < local.vertices.size(); ++i)
    out->vertices[i] = R * local.vertices[i] + p;
  out->normals.resize(local.faces.size());
  out->offsets.resize(local.faces.size());
  for (size_t i = 0; i < local.faces.size(); ++i) {
    out->normals[i] = R * local.faces[i].normal;
    out->offsets[i] = local.faces[i].offset + out->normals[i].dot(p);
  }
  out->edges = &edges;
  out->R = R;
  out->center = R * local.centroid + p;
  out->radius = local.radius;
  out->lo = Vector3d::Constant(std::numeric_limits<double>::infinity());
  out->hi = -out->lo;
  for (const Vector3d& v : out->vertices) {
    out->lo = out->lo.cwiseMin(v);
    out->hi = out->hi.cwiseMax(v);
  }
}

void CollidePolytopes(const WorldPolytope& a, const WorldPolytope& b, double tolerance,
                      double reference_length, double edge_slop, std::vector<ContactPoint>* out,
                      SatHint* hint) {
  // Bounding boxes first, then last time's separating axis: most nearby pairs are apart.
  for (int k = 0; k < 3; ++k) {
    if (a.lo[k] - b.hi[k] > -tolerance || b.lo[k] - a.hi[k] > -tolerance) return;
  }
  if (hint != nullptr) {
    double s = -std::numeric_limits<double>::infinity();
    switch (hint->kind) {
      case SatHint::Kind::kFaceA:
        s = MinDot(b.vertices, a.normals[hint->index]) - a.offsets[hint->index];
        break;
      case SatHint::Kind::kFaceB:
        s = MinDot(a.vertices, b.normals[hint->index]) - b.offsets[hint->index];
        break;
      case SatHint::Kind::kEdge:
        s = MinDot(b.vertices, hint->axis) - MaxDot(a.vertices, hint->axis);
        break;
      case SatHint::Kind::kNone: break;
    }
    if (s > -tolerance) return;
    hint->kind = SatHint::Kind::kNone;
  }
  // Separating-axis test; s > -tolerance on any axis means no point is deep enough.
  double best_a = -std::numeric_limits<double>::infinity();
  int face_a = -1;
  for (size_t i = 0; i < a.normals.size(); ++i) {
    const double s = MinDot(b.vertices, a.normals[i]) - a.offsets[i];
    if (s > -tolerance) {
      if (hint != nullptr)
        *hint = SeparatedBy(SatHint::Kind::kFaceA, static_cast<int>(i), Vector3d::Zero());
      return;
    }
    if (s > best_a) {
      best_a = s;
      face_a = static_cast<int>(i);
    }
  }
  double best_b = -std::numeric_limits<double>::infinity();
  int face_b = -1;
  for (size_t j = 0; j < b.normals.size(); ++j) {
    const double s = MinDot(a.vertices, b.normals[j]) - b.offsets[j];
    if (s > -tolerance) {
      if (hint != nullptr)
        *hint = SeparatedBy(SatHint::Kind::kFaceB, static_cast<int>(j), Vector3d::Zero());
      return;
    }
    if (s > best_b) {
      best_b = s;
      face_b = static_cast<int>(j);
    }
  }
  const double best_face = std::max(best_a, best_b);
  const double edge_threshold = best_face + edge_slop + 0.05 * std::abs(best_face);
  if (hint != nullptr && hint->depth_valid) {
    const double move_a = (a.R - hint->Ra).norm() * a.radius + (a.center - hint->ca).norm();
    const double move_b = (b.R - hint->Rb).norm() * b.radius + (b.center - hint->cb).norm();
    const double depth = hint->depth - move_a - move_b;
    // Every edge axis then separates by at most -depth: less than -tolerance (no separation)
    // and not more than the threshold (no edge contact).
    if (depth > tolerance && -depth <= edge_threshold) {
      if (best_b <= best_a + 0.1 * edge_slop + 0.02 * std::abs(best_a)) {
        FaceContact(a, face_a, b, false, tolerance, reference_length, out);
      } else {
        FaceContact(b, face_b, a, true, tolerance, reference_length, out);
      }
      return;
    }
  }
  // Faces touching within a sliver (packed neighbours, flush CAD parts, where the depth
  // certificate below cannot hold): the face contact is taken without the edge-edge loop, which
  // was most of the cost of a check on the ASAP beam (35k loops of about 3,600 edge pairs). An
  // edge contact would have to beat the faces by edge_slop, so it would be a separation; and the
  // face contact's points are at most -best_face deep, so where an edge axis would have
  // separated the pair the force added is at most that of a sliver's sink.
  if (best_face >= -(tolerance + kSliver * (a.radius + b.radius))) {
    if (hint != nullptr) hint->depth_valid = false;
    if (best_b <= best_a + 0.1 * edge_slop + 0.02 * std::abs(best_a)) {
      FaceContact(a, face_a, b, false, tolerance, reference_length, out);
    } else {
      FaceContact(b, face_b, a, true, tolerance, reference_length, out);
    }
    return;
  }
  // Edge-edge axes, only for pairs whose arcs cross on the Gauss map (the pairs that form a
  // face of the Minkowski difference); the others cannot give the separating axis.
  double best_e = -std::numeric_limits<double>::infinity();
  Vector3d edge_n = Vector3d::Zero();
  Vector3d edge_a0, edge_a1, edge_b0, edge_b1;
  bool have_edge = false;
  for (const PolytopeEdge& ea : *a.edges) {
    const Vector3d& na = a.normals[ea.f0];
    const Vector3d& nb = a.normals[ea.f1];
    const Vector3d bxa = nb.cross(na);
    const Vector3d& pa0 = a.vertices[ea.v0];
    const Vector3d da = a.vertices[ea.v1] - pa0;
    for (const PolytopeEdge& eb : *b.edges) {
      const Vector3d nc = -b.normals[eb.f0];
      const Vector3d nd = -b.normals[eb.f1];
      const double cba = nc.dot(bxa), dba = nd.dot(bxa);
      if (cba * dba >= 0.0) continue;
      const Vector3d dxc = nd.cross(nc);
      const double adc = na.dot(dxc), bdc = nb.dot(dxc);
      if (adc * bdc >= 0.0 || cba * bdc <= 0.0) continue;
      const Vector3d& pb0 = b.vertices[eb.v0];
      const Vector3d db = b.vertices[eb.v1] - pb0;
      Vector3d n = da.cross(db);
      const double len = n.norm();
      if (len < kParallel * da.norm() * db.norm()) continue;
      n /= len;
      if (n.dot(pa0 - a.center) < 0.0) n = -n;
      double s = n.dot(pb0 - pa0);
      // The edge lines' distance is the separation along n only when both edges support their
      // polytopes along n. The Gauss-map test above passed for edges that do not (on the ASAP
      // beam's pieces: +3 mm claimed, -2.6 mm true), which dropped resting contacts at random
      // and made the integrator fail Newton iterations. Confirm a separation with the support
      // points.
      if (s > -tolerance) s = std::min(s, MinDot(b.vertices, n) - MaxDot(a.vertices, n));
      if (s > -tolerance) {
        if (hint != nullptr) *hint = SeparatedBy(SatHint::Kind::kEdge, 0, n);
        return;
      }
      if (s > best_e) {
        best_e = s;
        edge_n = n;
        edge_a0 = pa0;
        edge_a1 = pa0 + da;
        edge_b0 = pb0;
        edge_b1 = pb0 + db;
        have_edge = true;
      }
    }
  }
  if (hint != nullptr) {
    // Overlapping: store the certificate. Near-parallel edge pairs are not tested; their
    // Minkowski facets are slivers under 1e-6 x the edge lengths wide, hence the margin.
    hint->depth_valid = true;
    hint->depth =
        -(have_edge ? std::max(best_face, best_e) : best_face) - kSliver * (a.radius + b.radius);
    hint->Ra = a.R;
    hint->Rb = b.R;
    hint->ca = a.center;
    hint->cb = b.center;
  }
  if (have_edge && best_e > edge_threshold) {
    Vector3d pa, pb;
    ClosestSegmentPoints(edge_a0, edge_a1, edge_b0, edge_b1, &pa, &pb);
    ContactPoint c;
    c.point = 0.5 * (pa + pb);
    c.normal = edge_n;
    c.depth = -best_e;
    c.weight = 1.0;
    c.load = std::max(0.0, c.depth - tolerance);
    out->push_back(c);
    return;
  }
  // Prefer A's face unless B's is clearly better: parallel faces give equal separations, and
  // flipping the reference on rounding noise would make the manifold (and the force) jump.
  if (best_b <= best_a + 0.1 * edge_slop + 0.02 * std::abs(best_a)) {
    FaceContact(a, face_a, b, false, tolerance, reference_length, out);
  } else {
    FaceContact(b, face_b, a, true, tolerance, reference_length, out);
  }
}

void CollidePolytopeSphere(const WorldPolytope& a, const Vector3d& center, double radius,
                           double tolerance, std::vector<ContactPoint>* out) {
  double s_max = -std::numeric_limits<double>::infinity();
  int face = -1;
  for (size_t i = 0; i < a.normals.size(); ++i) {
    const double s = a.normals[i].dot(center) - a.offsets[i];
    if (s > radius - tolerance) return;  // separated along a face normal
    if (s > s_max) {
      s_max = s;
      face = static_cast<int>(i);
    }
  }
  Vector3d q = center, n = Vector3d::UnitZ();
  double dist = 0.0;
  if (s_max <= 0.0) {
    // Centre inside: push out through the nearest face.
    n = a.normals[face];
    q = center - s_max * n;
    dist = s_max;
  } else {
    // Closest point of the surface: face interiors, then edges.
    double best = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < a.normals.size(); ++i) {
      const double s = a.normals[i].dot(center) - a.offsets[i];
      if (s <= 0.0) continue;
      const Vector3d proj = center - s * a.normals[i];
      const std::vector<int>& loop = a.local->faces[i].loop;
      bool inside = true;
      for (size_t k = 0; k < loop.size(); ++k) {
        const Vector3d& v0 = a.vertices[loop[k]];
        const Vector3d& v1 = a.vertices[loop[(k + 1) % loop.size()]];
        if ((v1 - v0).cross(a.normals[i]).dot(proj - v0) > 0.0) {
          inside = false;
          break;
        }
      }
      if (inside && s < best) {
        best = s;
        q = proj;
      }
    }
    for (const std::array<int, 2>& e : a.local->edges) {
      const Vector3d& v0 = a.vertices[e[0]];
      const Vector3d& v1 = a.vertices[e[1]];
      const Vector3d d = v1 - v0;
      const double t =
          std::clamp((center - v0).dot(d) / std::max(d.squaredNorm(), 1e-30), 0.0, 1.0);
      const Vector3d p = v0 + t * d;
      const double dd = (center - p).norm();
      if (dd < best) {
        best = dd;
        q = p;
      }
    }
    dist = best;
    if (dist <= 0.0) return;
    n = (center - q) / dist;
  }
  const double depth = radius - dist;
  if (depth < tolerance) return;
  ContactPoint c;
  c.point = 0.5 * (q + (center - radius * n));
  c.normal = n;
  c.depth = depth;
  c.weight = 4.0;
  c.load = c.weight * (depth - tolerance);
  out->push_back(c);
}

void CollideSpheres(const Vector3d& ca, double ra, const Vector3d& cb, double rb, double tolerance,
                    std::vector<ContactPoint>* out) {
  const Vector3d d = cb - ca;
  const double dist = d.norm();
  const double depth = ra + rb - dist;
  if (depth < tolerance || dist <= 0.0) return;
  const Vector3d n = d / dist;
  ContactPoint c;
  c.point = ca + (ra - 0.5 * depth) * n;
  c.normal = n;
  c.depth = depth;
  c.weight = 4.0;
  c.load = c.weight * (depth - tolerance);
  out->push_back(c);
}

void CollideGroundPolytope(double height, const WorldPolytope& b, double tolerance,
                           std::vector<ContactPoint>* out) {
  for (const Vector3d& v : b.vertices) {
    const double depth = height - v.z();
    if (depth < tolerance) continue;
    ContactPoint c;
    c.point = Vector3d(v.x(), v.y(), v.z() + 0.5 * depth);
    c.normal = Vector3d::UnitZ();
    c.depth = depth;
    c.weight = 1.0;
    c.load = depth - tolerance;
    out->push_back(c);
  }
}

void CollideGroundSphere(double height, const Vector3d& center, double radius, double tolerance,
                         std::vector<ContactPoint>* out) {
  const double depth = height - (center.z() - radius);
  if (depth < tolerance) return;
  ContactPoint c;
  c.point = Vector3d(center.x(), center.y(), height - 0.5 * depth);
  c.normal = Vector3d::UnitZ();
  c.depth = depth;
  c.weight = 4.0;
  c.load = c.weight * (depth - tolerance);
  out->push_back(c);
}

}  // namespace dismantle
