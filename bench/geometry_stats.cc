// Prints the contact geometry of a scene (pieces, vertices, faces, edges per body) and the cost
// of one contact evaluation pass over every pair, to find what makes a scene's checks slow.
//   geometry_stats SCENE.json
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/geometry/body_geometry.h"
#include "core/geometry/polytope_contact.h"
#include "tests/support/scene_files.h"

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
