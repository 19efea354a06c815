#include "tests/support/scene_families.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <utility>

#include "core/scene/mass_properties.h"

namespace dismantle::testing {
namespace {

using Eigen::Vector3d;

// Portable uniform numbers (std distributions differ between standard libraries).
class Rng {
 public:
  explicit Rng(uint32_t seed) : gen_(seed) {}
  double Uniform(double lo, double hi) {
    return lo + (hi - lo) * (static_cast<double>(gen_()) / 4294967296.0);
  }
  int Int(int lo, int hi) {
    return lo + static_cast<int>(gen_() % static_cast<uint32_t>(hi - lo + 1));
  }

 private:
  std::mt19937 gen_;
};

MassProperties BoxProps(const Vector3d& size, double density) {
  MassProperties mp;
  mp.mass = density * size.prod();
  const Vector3d s2 = size.cwiseProduct(size);
  mp.I_Bcm = Eigen::Matrix3d::Zero();
  mp.I_Bcm(0, 0) = mp.mass * (s2.y() + s2.z()) / 12.0;
  mp.I_Bcm(1, 1) = mp.mass * (s2.x() + s2.z()) / 12.0;
  mp.I_Bcm(2, 2) = mp.mass * (s2.x() + s2.y()) / 12.0;
  return mp;
}

Pose PoseAt(const Vector3d& p, const Vector3d& rpy) {
  Pose X;
  X.p = p;
  X.q = QuaternionFromRpy(rpy.x(), rpy.y(), rpy.z());
  return X;
}

Case Make(std::string family, std::string name, Scene scene, bool stable, double margin) {
  Case c;
  c.family = std::move(family);
  c.name = std::move(name);
  c.mask = scene.MovableMask();
  c.scene = std::move(scene);
  c.expected_stable = stable;
  c.margin = margin;
  return c;
}

}  // namespace

Body MakeBox(int id, const Vector3d& size, const Vector3d& p, double density, const Vector3d& rpy,
             double friction) {
  Body b;
  b.id = id;
  b.name = "box " + std::to_string(id);
  b.shape = BoxShape{size};
  b.X_WB = PoseAt(p, rpy);
  b.density = density;
  b.friction = friction;
  b.mass_properties = BoxProps(size, density);
  return b;
}

Body MakeCylinder(int id, double radius, double length, const Vector3d& p, double density,
                  const Vector3d& rpy) {
  Body b;
  b.id = id;
  b.name = "cylinder " + std::to_string(id);
  b.shape = CylinderShape{radius, length};
  b.X_WB = PoseAt(p, rpy);
  b.density = density;
  MassProperties mp;
  mp.mass = density * M_PI * radius * radius * length;
  mp.I_Bcm = Eigen::Matrix3d::Zero();
  mp.I_Bcm(0, 0) = mp.I_Bcm(1, 1) = mp.mass * (3 * radius * radius + length * length) / 12.0;
  mp.I_Bcm(2, 2) = mp.mass * radius * radius / 2.0;
  b.mass_properties = mp;
  return b;
}

Body MakeMeshBox(int id, const Vector3d& size, const Vector3d& p, double density) {
  Body b = MakeBox(id, size, p, density);
  auto mesh = std::make_shared<TriangleMesh>();
  const Vector3d h = 0.5 * size;
  for (int i = 0; i < 8; ++i) {
    mesh->vertices.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(),
                                (i & 4) ? h.z() : -h.z());
  }
  const int quads[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
  for (const auto& q : quads) {
    mesh->triangles.push_back({q[0], q[1], q[2]});
    mesh->triangles.push_back({q[0], q[2], q[3]});
  }
  MeshShape shape;
  shape.mesh = std::move(mesh);
  b.shape = shape;
  b.name = "mesh box " + std::to_string(id);
  return b;
}

Case RandomTower(uint32_t seed, double min_margin, double scale) {
  Rng rng(seed * 2654435761u + 12345u);
  for (;;) {
    const int n = rng.Int(2, 6);
    std::vector<Vector3d> half(n), center(n);
    double z = 0.0;
    for (int i = 0; i < n; ++i) {
      half[i] = Vector3d(rng.Uniform(0.02, 0.06), rng.Uniform(0.02, 0.06), rng.Uniform(0.01, 0.05));
      if (i == 0) {
        center[i] = Vector3d(0, 0, half[i].z());
      } else {
        // Offsets shrink with height so that roughly half the towers stand.
        const double fx = rng.Uniform(-1.0, 1.0), fy = rng.Uniform(-1.0, 1.0);
        const double sx = std::min(half[i].x(), half[i - 1].x());
        const double sy = std::min(half[i].y(), half[i - 1].y());
        const double reach = 1.25 / std::sqrt(static_cast<double>(n - 1));
        center[i] = Vector3d(center[i - 1].x() + fx * reach * sx * 1.6,
                             center[i - 1].y() + fy * reach * sy * 1.6, 0.0);
      }
      center[i].z() = z + half[i].z();
      z += 2.0 * half[i].z();
    }
    // Margin at every interface: the COM of everything above inside the overlap rectangle.
    double worst = 1e9;
    bool overlap_ok = true;
    for (int k = 1; k < n; ++k) {
      double mass = 0.0;
      Vector3d com = Vector3d::Zero();
      for (int j = k; j < n; ++j) {
        const double m = half[j].prod();
        mass += m;
        com += m * center[j];
      }
      com /= mass;
      const double lox = std::max(center[k - 1].x() - half[k - 1].x(), center[k].x() - half[k].x());
      const double hix = std::min(center[k - 1].x() + half[k - 1].x(), center[k].x() + half[k].x());
      const double loy = std::max(center[k - 1].y() - half[k - 1].y(), center[k].y() - half[k].y());
      const double hiy = std::min(center[k - 1].y() + half[k - 1].y(), center[k].y() + half[k].y());
      if (hix - lox < 0.004 || hiy - loy < 0.004) overlap_ok = false;
      const double m = std::min({com.x() - lox, hix - com.x(), com.y() - loy, hiy - com.y()});
      worst = std::min(worst, m);
      if (std::abs(m) * scale < min_margin * scale) overlap_ok = false;
    }
    if (!overlap_ok) continue;
    Scene scene;
    scene.name = "random tower " + std::to_string(seed);
    for (int i = 0; i < n; ++i) {
      scene.bodies.push_back(MakeBox(i + 1, 2.0 * scale * half[i], scale * center[i]));
    }
    return Make(scale == 1.0 ? "random_tower" : "random_tower_x" + std::to_string(int(scale)),
                "seed " + std::to_string(seed), std::move(scene), worst > 0.0, scale * worst);
  }
}

Case PlankOnSupports(int drop_support) {
  Scene scene;
  scene.name = "plank on two supports";
  scene.bodies.push_back(MakeBox(1, Vector3d(0.1, 0.1, 0.1), Vector3d(-0.3, 0, 0.05)));
  scene.bodies.push_back(MakeBox(2, Vector3d(0.1, 0.1, 0.1), Vector3d(0.3, 0, 0.05)));
  scene.bodies.push_back(MakeBox(3, Vector3d(0.8, 0.1, 0.02), Vector3d(0, 0, 0.11)));
  Case c = Make("plank", drop_support == 0 ? "both supports" : "one support", std::move(scene),
                drop_support == 0, drop_support == 0 ? 0.25 : -0.25);
  if (drop_support != 0) c.mask &= ~(uint64_t{1} << (drop_support - 1));
  return c;
}

Case BoxOnIncline(double ratio, double mu) {
  const double slope = std::atan(ratio * mu);
  Scene scene;
  scene.name = "box on incline";
  Body incline =
      MakeBox(1, Vector3d(1.0, 0.4, 0.1), Vector3d(0, 0, 1.0), 2000, Vector3d(0, slope, 0), mu);
  incline.fixed = true;
  const Eigen::Matrix3d R = incline.X_WB.q.toRotationMatrix();
  const Vector3d p = incline.X_WB.p + R * Vector3d(0, 0, 0.05 + 0.05);
  scene.bodies.push_back(incline);
  scene.bodies.push_back(MakeBox(2, Vector3d(0.1, 0.1, 0.1), p, 500, Vector3d(0, slope, 0), mu));
  return Make("incline", "tan/mu " + std::to_string(ratio), std::move(scene), ratio < 1.0,
              1.0 - ratio);
}

Case HeavyStack(double overhang) {
  Scene scene;
  scene.name = "heavy stack";
  scene.bodies.push_back(MakeBox(1, Vector3d(1, 1, 1), Vector3d(0, 0, 0.5), 1000));
  scene.bodies.push_back(MakeBox(2, Vector3d(1, 1, 1), Vector3d(0.2, 0, 1.5), 1000));
  scene.bodies.push_back(MakeBox(3, Vector3d(1, 1, 1), Vector3d(0.7 + overhang, 0, 2.5), 1000));
  // Interface 2-3: COM of block 3 vs block 2's edge at x = 0.7.
  return Make("heavy_stack", "overhang " + std::to_string(overhang), std::move(scene),
              overhang < 0.0, -overhang);
}

Case FrictionHeldBlock(double mu) {
  const double interference = 1e-4;
  Scene scene;
  scene.name = "block held by friction";
  Body left = MakeBox(1, Vector3d(0.1, 0.2, 0.3), Vector3d(-0.1 + interference, 0, 0.45), 2000,
                      Vector3d::Zero(), mu);
  Body right = MakeBox(2, Vector3d(0.1, 0.2, 0.3), Vector3d(0.1 - interference, 0, 0.45), 2000,
                       Vector3d::Zero(), mu);
  left.fixed = right.fixed = true;
  scene.bodies.push_back(left);
  scene.bodies.push_back(right);
  scene.bodies.push_back(
      MakeBox(3, Vector3d(0.1, 0.1, 0.1), Vector3d(0, 0, 0.5), 500, Vector3d::Zero(), mu));
  return Make("friction_held", "mu " + std::to_string(mu), std::move(scene), mu > 0.0, mu);
}

Case CylinderOnBox(double offset) {
  Scene scene;
  scene.name = "cylinder on box";
  scene.bodies.push_back(MakeBox(1, Vector3d(0.2, 0.2, 0.1), Vector3d(0, 0, 0.05)));
  scene.bodies.push_back(MakeCylinder(2, 0.03, 0.12, Vector3d(0.1 + offset, 0, 0.16)));
  return Make("cylinder_on_box", "offset " + std::to_string(offset), std::move(scene), offset < 0.0,
              -offset);
}

Case BoxOnBox(double offset, bool as_mesh) {
  Scene scene;
  scene.name = as_mesh ? "mesh box on box" : "box on box";
  scene.bodies.push_back(MakeBox(1, Vector3d(0.1, 0.1, 0.1), Vector3d(0, 0, 0.05)));
  const Vector3d p(0.05 + offset, 0.0, 0.15);
  scene.bodies.push_back(as_mesh ? MakeMeshBox(2, Vector3d(0.1, 0.1, 0.1), p)
                                 : MakeBox(2, Vector3d(0.1, 0.1, 0.1), p));
  return Make(as_mesh ? "mesh_box_on_box" : "box_on_box", "offset " + std::to_string(offset),
              std::move(scene), offset < 0.0, -offset);
}

Case HarmonicStack(double factor) {
  const double L = 0.1;
  Scene scene;
  scene.name = "harmonic stack";
  // Base box on the ground, then three books; book k from the top overhangs the one below by
  // factor * L / (2k).
  std::vector<double> x(4, 0.0);
  for (int level = 1; level <= 3; ++level) {
    const int k_from_top = 4 - level;
    x[level] = x[level - 1] + factor * L / (2.0 * k_from_top);
  }
  for (int level = 0; level < 4; ++level) {
    scene.bodies.push_back(
        MakeBox(level + 1, Vector3d(L, 0.1, 0.05), Vector3d(x[level], 0, 0.025 + 0.05 * level)));
  }
  // Margin: the worst interface, combined COM above vs the edge below.
  double worst = 1e9;
  for (int level = 1; level < 4; ++level) {
    double com = 0.0;
    for (int j = level; j < 4; ++j)
      com += x[j];
    com /= (4 - level);
    worst = std::min(worst, x[level - 1] + L / 2 - com);
  }
  return Make("harmonic", "factor " + std::to_string(factor), std::move(scene), factor < 1.0,
              worst);
}

Case JengaTower(int levels, JengaLevel level, bool swapped) {
  constexpr double kLength = 0.075, kWidth = 0.025, kHeight = 0.015;
  constexpr double kDensity = 600.0, kFriction = 0.5;
  const Vector3d origin = swapped ? Vector3d::Zero() : Vector3d(0.1, -0.07, 0.0);
  const int tested = levels / 2;
  Scene scene;
  scene.ground.friction = kFriction;
  int id = 1;
  for (int k = 0; k < levels; ++k) {
    const bool crossed = k % 2 == 1;
    for (int slot = 0; slot < 3; ++slot) {
      if (k == tested) {
        const bool keep = level == JengaLevel::kFull ||
                          (level == JengaLevel::kMiddleOnly && slot == 1) ||
                          (level == JengaLevel::kOneSide && slot == 0) ||
                          (level == JengaLevel::kBothSides && slot != 1);
        if (!keep) continue;
      }
      const double offset = (slot - 1) * kWidth;
      const double z = (k + 0.5) * kHeight;
      const Vector3d p = origin + (crossed ? Vector3d(offset, 0, z) : Vector3d(0, offset, z));
      Vector3d size(kLength, kWidth, kHeight);
      Vector3d rpy = Vector3d::Zero();
      if (crossed && swapped) size = Vector3d(kWidth, kLength, kHeight);
      if (crossed && !swapped) rpy = Vector3d(0, 0, M_PI / 2);
      scene.bodies.push_back(MakeBox(id++, size, p, kDensity, rpy, kFriction));
    }
  }
  static const char* const kNames[] = {"full", "middle block only", "one side block only",
                                       "both side blocks"};
  const std::string name = std::to_string(levels) + " levels, level " + std::to_string(tested) +
                           ": " + kNames[static_cast<int>(level)] +
                           (swapped ? " (swapped boxes)" : " (turned, off the origin)");
  scene.name = "jenga " + name;
  const bool stable = level != JengaLevel::kOneSide;
  return Make("jenga", name, std::move(scene), stable, stable ? kWidth / 2 : -kWidth / 2);
}

Case MasonryArch(int voussoirs, double heyman_factor) {
  constexpr double kRadius = 1.0, kDepth = 0.5, kDensity = 2500.0, kFriction = 0.9;
  constexpr double kHeymanRatio = 0.1075;  // minimum t / R of a semicircular arch
  constexpr double kSpringing = 0.3;       // height of the abutments' tops
  const double t = heyman_factor * kHeymanRatio * kRadius;
  const double r_in = kRadius - t / 2, r_out = kRadius + t / 2;
  Scene scene;
  scene.ground.friction = kFriction;
  for (int i = 0; i < voussoirs; ++i) {
    const double a0 = M_PI * i / voussoirs, a1 = M_PI * (i + 1) / voussoirs;
    const double am = 0.5 * (a0 + a1);
    const Vector3d center(kRadius * std::cos(am), 0.0, kSpringing + kRadius * std::sin(am));
    auto mesh = std::make_shared<TriangleMesh>();
    // Vertices 0-3 at y = -depth/2 (inner a0, outer a0, outer a1, inner a1), 4-7 at +depth/2.
    for (double y : {-kDepth / 2, kDepth / 2}) {
      for (auto [r, a] : {std::pair{r_in, a0}, {r_out, a0}, {r_out, a1}, {r_in, a1}}) {
        mesh->vertices.push_back(Vector3d(r * std::cos(a), y, kSpringing + r * std::sin(a)) -
                                 center);
      }
    }
    // Outward triangles: the y faces, then the four sides (inner, outer and the two joints).
    const int quads[6][4] = {{0, 1, 2, 3}, {4, 7, 6, 5}, {0, 4, 5, 1},
                             {1, 5, 6, 2}, {2, 6, 7, 3}, {3, 7, 4, 0}};
    for (const auto& q : quads) {
      for (const auto& tri : {std::array<int, 3>{q[0], q[1], q[2]}, {q[0], q[2], q[3]}}) {
        const Vector3d& a = mesh->vertices[tri[0]];
        const Vector3d n = (mesh->vertices[tri[1]] - a).cross(mesh->vertices[tri[2]] - a);
        // The centroid is inside: flip triangles that face it.
        if (n.dot(a) < 0) {
          mesh->triangles.push_back({tri[0], tri[2], tri[1]});
        } else {
          mesh->triangles.push_back({tri[0], tri[1], tri[2]});
        }
      }
    }
    Body b = MakeBox(i + 1, Vector3d(0.1, 0.1, 0.1), center, kDensity, Vector3d::Zero(), kFriction);
    b.name = "voussoir " + std::to_string(i + 1);
    b.mass_properties = ScaleByDensity(*MeshVolumeProperties(*mesh), kDensity);
    MeshShape shape;
    shape.mesh = std::move(mesh);
    b.shape = shape;
    scene.bodies.push_back(std::move(b));
  }
  for (int side : {1, -1}) {
    Body abutment =
        MakeBox(voussoirs + (side > 0 ? 1 : 2), Vector3d(0.4, kDepth + 0.1, kSpringing),
                Vector3d(side * kRadius, 0, kSpringing / 2), kDensity, Vector3d::Zero(), kFriction);
    abutment.fixed = true;
    abutment.name = side > 0 ? "abutment +x" : "abutment -x";
    scene.bodies.push_back(std::move(abutment));
  }
  char name[64];
  std::snprintf(name, sizeof(name), "%d voussoirs, t = %.2f x minimum", voussoirs, heyman_factor);
  scene.name = std::string("arch ") + name;
  const bool stable = heyman_factor > 1.0;
  return Make("arch", name, std::move(scene), stable, heyman_factor - 1.0);
}

Case BrickWall(int per_row, WallRemoval removal, int rows) {
  constexpr double kLength = 0.2, kDepth = 0.1, kHeight = 0.06;
  constexpr double kDensity = 1800.0, kFriction = 0.6;
  Scene scene;
  scene.ground.friction = kFriction;
  const double x0 = -(per_row - 1) * kLength / 2;
  struct Brick {
    int row;
    double x, length;
  };
  std::vector<Brick> bricks;
  for (int row = 0; row < rows; ++row) {
    if (row % 2 == 1) {
      bricks.push_back({row, x0 - kLength / 4, kLength / 2});
      for (int i = 0; i + 1 < per_row; ++i)
        bricks.push_back({row, x0 + kLength / 2 + i * kLength, kLength});
      bricks.push_back({row, x0 + (per_row - 1) * kLength + kLength / 4, kLength / 2});
    } else {
      for (int i = 0; i < per_row; ++i)
        bricks.push_back({row, x0 + i * kLength, kLength});
    }
  }
  // Bricks by row and index: bottom row 0 .. per_row - 1, then the middle row, then the top.
  std::vector<bool> removed(bricks.size(), false);
  const int middle = per_row / 2;
  switch (removal) {
    case WallRemoval::kNone: break;
    case WallRemoval::kTopBrick: removed[bricks.size() - 1 - middle] = true; break;
    case WallRemoval::kBottomEndBrick: removed[0] = true; break;
    case WallRemoval::kTwoBottomBricks: removed[middle - 1] = removed[middle] = true; break;
  }
  int id = 1;
  for (size_t k = 0; k < bricks.size(); ++k) {
    if (removed[k]) continue;
    const Brick& b = bricks[k];
    scene.bodies.push_back(MakeBox(id++, Vector3d(b.length, kDepth, kHeight),
                                   Vector3d(b.x, 0, (b.row + 0.5) * kHeight), kDensity,
                                   Vector3d::Zero(), kFriction));
  }
  static const char* const kNames[] = {"whole", "without a top brick",
                                       "without the bottom end brick", "without two bottom bricks"};
  std::string name =
      std::to_string(bricks.size()) + " bricks, " + kNames[static_cast<int>(removal)];
  if (rows != 3) name = std::to_string(rows) + " rows, " + name;
  scene.name = "brick wall " + name;
  const bool stable = removal == WallRemoval::kNone || removal == WallRemoval::kTopBrick;
  // The unstable cases leave a brick with no support: its centre is a quarter brick (or more)
  // from anything under it.
  return Make("wall", name, std::move(scene), stable, stable ? kLength / 4 : -kLength / 4);
}

std::vector<Case> PackedCases(int max_levels) {
  std::vector<Case> cases;
  for (int levels : {6, 12, 18}) {
    if (levels > max_levels) continue;
    for (JengaLevel level : {JengaLevel::kFull, JengaLevel::kMiddleOnly, JengaLevel::kOneSide,
                             JengaLevel::kBothSides}) {
      for (bool swapped : {true, false})
        cases.push_back(JengaTower(levels, level, swapped));
    }
  }
  for (int per_row : {3, 5}) {
    for (WallRemoval removal : {WallRemoval::kNone, WallRemoval::kTopBrick,
                                WallRemoval::kBottomEndBrick, WallRemoval::kTwoBottomBricks})
      cases.push_back(BrickWall(per_row, removal));
  }
  for (int voussoirs : {11, 13, 17}) {
    for (double factor : {0.7, 1.4})
      cases.push_back(MasonryArch(voussoirs, factor));
  }
  return cases;
}

std::vector<Case> AllCases(int random_count, uint32_t seed0, int large_count) {
  std::vector<Case> cases;
  for (int i = 0; i < random_count; ++i)
    cases.push_back(RandomTower(seed0 + i));
  for (int i = 0; i < large_count; ++i)
    cases.push_back(RandomTower(seed0 + 10000 + i, 0.002, 10.0));
  for (int drop : {0, 1, 2})
    cases.push_back(PlankOnSupports(drop));
  for (double r : {0.5, 0.7, 0.9, 1.1, 1.3})
    cases.push_back(BoxOnIncline(r));
  for (double o : {-0.05, 0.05})
    cases.push_back(HeavyStack(o));
  for (double mu : {0.6, 0.0})
    cases.push_back(FrictionHeldBlock(mu));
  for (double o : {-0.01, -0.005, 0.005, 0.01})
    cases.push_back(CylinderOnBox(o));
  for (bool mesh : {false, true}) {
    for (double o : {-0.005, 0.005})
      cases.push_back(BoxOnBox(o, mesh));
  }
  for (double f : {0.9, 1.1})
    cases.push_back(HarmonicStack(f));
  return cases;
}

}  // namespace dismantle::testing
