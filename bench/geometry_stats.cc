// Prints the contact geometry of a scene (pieces, vertices, faces, edges per body), how well the
// convex pieces of each mesh body fit the mesh (volume error, how deep the pieces reach outside
// it) and the cost of one contact evaluation pass over every pair, to find what makes a scene's
// checks slow; and what the server's geometry cache saves (first plan, next plan, restart).
//   geometry_stats SCENE.json
#include <stdlib.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "api/geometry_cache.h"
#include "core/geometry/body_geometry.h"
#include "core/geometry/polytope_contact.h"
#include "core/scene/mass_properties.h"
#include "db/store.h"
#include "tests/support/scene_files.h"

namespace {

using Eigen::Vector3d;

// Closest point to p on the triangle abc (by the triangle's Voronoi regions).
Vector3d ClosestOnTriangle(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                           const Vector3d& c) {
  const Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
    return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  }
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Generalised winding number of a closed mesh at p (1 inside, 0 outside).
double Winding(const dismantle::TriangleMesh& mesh, const Vector3d& p) {
  double total = 0.0;
  for (const auto& t : mesh.triangles) {
    const Vector3d a = mesh.vertices[t[0]] - p, b = mesh.vertices[t[1]] - p,
                   c = mesh.vertices[t[2]] - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    total += 2.0 * std::atan2(a.dot(b.cross(c)),
                              la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb);
  }
  return total / (4.0 * M_PI);
}

// How far the pieces reach outside the mesh: the largest distance to the mesh of a sample point
// (face centroids, and points halfway from each centroid to the face's corners) that lies
// outside it. The penetration a contact may report between two touching parts is up to this.
double OutsideDepth(const dismantle::TriangleMesh& mesh,
                    const std::vector<dismantle::ConvexPolytope>& pieces) {
  double worst = 0.0;
  for (const auto& piece : pieces) {
    for (const auto& face : piece.faces) {
      Vector3d centroid = Vector3d::Zero();
      for (int v : face.loop)
        centroid += piece.vertices[v];
      centroid /= static_cast<double>(face.loop.size());
      std::vector<Vector3d> samples{centroid};
      for (int v : face.loop)
        samples.push_back(0.5 * (centroid + piece.vertices[v]));
      for (const Vector3d& p : samples) {
        if (Winding(mesh, p) > 0.5) continue;
        double d = 1e300;
        for (const auto& t : mesh.triangles) {
          d = std::min(d, (p - ClosestOnTriangle(p, mesh.vertices[t[0]], mesh.vertices[t[1]],
                                                 mesh.vertices[t[2]]))
                              .norm());
        }
        worst = std::max(worst, d);
      }
    }
  }
  return worst;
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// The scene's geometry through the server's cache, side by side: the first plan (built and
// stored), a second plan (memory), and the first plan after a restart (read from the store).
void PrintCacheTimes(const dismantle::Scene& scene) {
  char dir[] = "/tmp/geometry-stats-XXXXXX";
  if (::mkdtemp(dir) == nullptr) return;
  {
    auto store = dismantle::db::Store::Open(std::string(dir) + "/cache.db");
    if (!store) {
      std::fprintf(stderr, "%s\n", store.error().ToString().c_str());
      return;
    }
    dismantle::db::SceneRecord record;
    record.id = "bench";
    record.name = "bench";
    record.bodies = static_cast<int>(scene.bodies.size());
    record.json = "{}";
    (void)(*store)->PutScene(record);
    double first_s = 0.0;
    double cached_s = 0.0;
    double restart_s = 0.0;
    {
      dismantle::api::GeometryCache cache({}, store->get());
      auto t = std::chrono::steady_clock::now();
      auto first = cache.Get("bench", scene, {});
      first_s = SecondsSince(t);
      t = std::chrono::steady_clock::now();
      auto again = cache.Get("bench", scene, {});
      cached_s = SecondsSince(t);
      if (!first || !again || *first != *again) std::fprintf(stderr, "cache miss on reuse\n");
    }
    dismantle::api::GeometryCache restarted({}, store->get());
    auto t = std::chrono::steady_clock::now();
    auto loaded = restarted.Get("bench", scene, {});
    restart_s = SecondsSince(t);
    auto blob = (*store)->GetSceneGeometry("bench", dismantle::GeometryOptionsKey({}));
    const size_t blob_bytes = blob && *blob ? (*blob)->data.size() : 0;
    std::printf(
        "geometry via the cache: first plan %.3f s (built, stored), next plan %.6f s "
        "(memory), after a restart %.4f s (store, %zu-byte blob, %s)\n",
        first_s, cached_s, restart_s, blob_bytes,
        loaded && restarted.stats().loads == 1 ? "not rebuilt" : "REBUILT");
  }
  std::filesystem::remove_all(dir);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s SCENE.json\n", argv[0]);
    return 2;
  }
  auto scene = dismantle::testing::LoadSceneFile(argv[1]);
  if (!scene) {
    std::fprintf(stderr, "%s\n", scene.error().ToString().c_str());
    return 2;
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto geometry = dismantle::BuildSceneGeometry(*scene);
  const double build_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!geometry) {
    std::fprintf(stderr, "%s\n", geometry.error().ToString().c_str());
    return 2;
  }
  std::printf("geometry built in %.3f s\n", build_s);
  PrintCacheTimes(*scene);
  std::vector<std::vector<dismantle::WorldPolytope>> world(scene->bodies.size());
  std::vector<std::vector<std::vector<dismantle::PolytopeEdge>>> edges(scene->bodies.size());
  for (size_t i = 0; i < scene->bodies.size(); ++i) {
    const auto& g = (*geometry)->bodies[i];
    int v = 0, f = 0, e = 0;
    for (const auto& piece : g.pieces) {
      v += piece.vertices.size();
      f += piece.faces.size();
      e += piece.edges.size();
    }
    std::printf("body %d: %zu pieces, %d vertices, %d faces, %d edges, size %.4f m\n",
                scene->bodies[i].id, g.pieces.size(), v, f, e, g.size);
    // Fit of a mesh body's pieces (the body frame is the mesh frame for a plain mesh shape).
    if (const auto* mesh = std::get_if<dismantle::MeshShape>(&scene->bodies[i].shape)) {
      auto props = dismantle::MeshVolumeProperties(*mesh->mesh);
      double pieces_volume = 0.0;
      for (const auto& piece : g.pieces)
        pieces_volume += dismantle::PolytopeVolume(piece);
      if (props) {
        std::printf(
            "  fit: mesh volume %.4g cm^3, pieces %.4g cm^3, volume error %+.2f %%, "
            "outside depth %.3f mm\n",
            props->mass * 1e6, pieces_volume * 1e6,
            100.0 * (pieces_volume - props->mass) / props->mass,
            OutsideDepth(*mesh->mesh, g.pieces) * 1e3);
      }
    }
    edges[i].resize(g.pieces.size());
    world[i].resize(g.pieces.size());
    for (size_t k = 0; k < g.pieces.size(); ++k) {
      edges[i][k] = dismantle::EdgeAdjacency(g.pieces[k]);
      const auto& X = scene->bodies[i].X_WB;
      dismantle::PoseWorldPolytope(g.pieces[k], edges[i][k], X.q.toRotationMatrix(), X.p,
                                   &world[i][k]);
    }
  }
  std::vector<dismantle::ContactPoint> points;
  const auto t1 = std::chrono::steady_clock::now();
  int pairs = 0;
  for (size_t i = 0; i < world.size(); ++i) {
    for (size_t j = i + 1; j < world.size(); ++j) {
      for (const auto& a : world[i]) {
        for (const auto& b : world[j]) {
          const double reach = a.radius + b.radius;
          if ((a.center - b.center).squaredNorm() > reach * reach) continue;
          ++pairs;
          dismantle::CollidePolytopes(a, b, 0.0, 0.05, 5e-5, &points);
        }
      }
    }
  }
  const double pass_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  std::printf("one contact pass: %d piece pairs, %zu points, %.3f ms\n", pairs, points.size(),
              pass_s * 1e3);
  for (const auto& p : points) {
    if (p.depth > 1e-6) {
      std::printf("  deep point depth %.3g m at (%.4f %.4f %.4f) n (%.2f %.2f %.2f)\n", p.depth,
                  p.point.x(), p.point.y(), p.point.z(), p.normal.x(), p.normal.y(), p.normal.z());
    }
  }
  return 0;
}
