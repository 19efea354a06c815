#pragma once
// Removal-motion test scenes built in code (no licence issue): a box in a cage with or without a
// side window, and a peg in a tight hole. Shared by the motion tests and bench/motion_bench.

#include <vector>

#include <Eigen/Core>

#include "core/scene/scene.h"
#include "tests/support/scene_families.h"

namespace dismantle::testing {

/// Body id of the moving box in CageScene and of the peg in PegScene.
inline constexpr int kMoverId = 100;

/// A 1 m box resting on the floor of a closed cell 1.4 x 1.4 x 1.6 m with 0.1 m walls (fixed
/// bodies 1..9). With `window`, the +x wall has an opening |y| <= 0.6, z in [0.5, 1.65] whose
/// sill is 0.4 above the floor: the box must rise before it moves out, so no straight line
/// escapes (research/motion_planning.md §4.2, "tight" window).
inline Scene CageScene(bool window) {
  Scene scene;
  scene.name = window ? "cage with a side window" : "closed cage";
  int id = 1;
  auto wall = [&](const Eigen::Vector3d& size, const Eigen::Vector3d& p) {
    Body b = MakeBox(id++, size, p);
    b.fixed = true;
    scene.bodies.push_back(b);
  };
  wall({1.6, 1.6, 0.1}, {0, 0, 0.05});     // floor
  wall({1.6, 1.6, 0.1}, {0, 0, 1.75});     // roof
  wall({0.1, 1.6, 1.6}, {-0.75, 0, 0.9});  // -x
  wall({1.4, 0.1, 1.6}, {0, 0.75, 0.9});   // +y
  wall({1.4, 0.1, 1.6}, {0, -0.75, 0.9});  // -y
  if (window) {
    wall({0.1, 1.6, 0.4}, {0.75, 0, 0.3});        // below the sill
    wall({0.1, 1.6, 0.05}, {0.75, 0, 1.675});     // above the window
    wall({0.1, 0.2, 1.15}, {0.75, -0.7, 1.075});  // left of it
    wall({0.1, 0.2, 1.15}, {0.75, 0.7, 1.075});   // right of it
  } else {
    wall({0.1, 1.6, 1.6}, {0.75, 0, 0.9});
  }
  scene.bodies.push_back(MakeBox(kMoverId, {1, 1, 1}, {0, 0, 0.6}));
  return scene;
}

/// A 2 x 2 x 8 cm peg standing on the bottom of a 5 cm deep square hole with `clearance` on
/// each side (four fixed walls on a fixed plate, ids 1..5): only the exact +z axis gets it out
/// (a tilt of more than clearance / depth hits a wall).
inline Scene PegScene(double clearance = 2e-4) {
  Scene scene;
  scene.name = "peg in a tight hole";
  const double a = 0.02, depth = 0.05, w = 0.03;
  const double h = 0.5 * a + clearance;  // half width of the hole
  int id = 1;
  auto fixed = [&](const Eigen::Vector3d& size, const Eigen::Vector3d& p) {
    Body b = MakeBox(id++, size, p);
    b.fixed = true;
    scene.bodies.push_back(b);
  };
  const double plate = 0.01;
  const double span = 2 * (h + w);
  fixed({span, span, plate}, {0, 0, 0.5 * plate});
  const double zc = plate + 0.5 * depth;
  fixed({w, span, depth}, {h + 0.5 * w, 0, zc});
  fixed({w, span, depth}, {-(h + 0.5 * w), 0, zc});
  fixed({2 * h, w, depth}, {0, h + 0.5 * w, zc});
  fixed({2 * h, w, depth}, {0, -(h + 0.5 * w), zc});
  scene.bodies.push_back(MakeBox(kMoverId, {a, a, 0.08}, {0, 0, plate + 0.04}));
  return scene;
}

}  // namespace dismantle::testing
