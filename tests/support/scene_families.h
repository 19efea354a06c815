#pragma once
// Scene families with analytic stability truth, shared by the physics tests and bench/.

#include <cstdint>
#include <string>
#include <vector>

#include "core/scene/scene.h"

namespace dismantle::testing {

/// A scene, a configuration of it, and the verdict physics must give.
struct Case {
  std::string family;
  std::string name;
  Scene scene;
  uint64_t mask = 0;  ///< configuration to check (all movable bodies by default)
  bool expected_stable = false;
  double margin = 0.0;  ///< signed distance to the tipping/sliding limit, m (or ratio)
};

/// Adds a box body with full sizes `size` at `p` (rpy rotation), density kg/m^3. Mass properties
/// are computed here so that the families do not depend on the JSON layer.
Body MakeBox(int id, const Eigen::Vector3d& size, const Eigen::Vector3d& p, double density = 500,
             const Eigen::Vector3d& rpy = Eigen::Vector3d::Zero(), double friction = 0.6);
/// A cylinder body, axis along z after `rpy`.
Body MakeCylinder(int id, double radius, double length, const Eigen::Vector3d& p,
                  double density = 500, const Eigen::Vector3d& rpy = Eigen::Vector3d::Zero());
/// A box given as a closed 12-triangle mesh.
Body MakeMeshBox(int id, const Eigen::Vector3d& size, const Eigen::Vector3d& p,
                 double density = 500);

/// A random single column of 2-6 axis-aligned boxes (half sizes 2-6 x 2-6 x 1-5 cm) with exact
/// contact. Truth: at every interface the combined centre of mass of the boxes above lies inside
/// the overlap rectangle of the two faces. Every margin is at least `min_margin` in magnitude.
/// `scale` multiplies every length (and the margin): 10 gives towers of 0.4-1.2 m blocks.
Case RandomTower(uint32_t seed, double min_margin = 0.002, double scale = 1.0);

/// A plank on two supports; `drop_support` 0 keeps both (stable), 1 or 2 removes one (the plank
/// then overhangs the other: unstable).
Case PlankOnSupports(int drop_support);

/// A box on a fixed incline with tan(slope) = ratio * mu.
Case BoxOnIncline(double ratio, double mu = 0.6);

/// A stack of three 1 m, 1 t blocks; the top block's centre of mass `overhang` beyond the edge of
/// the block below (negative: inside).
Case HeavyStack(double overhang);

/// A block held between two fixed walls by a small interference fit; stable iff mu > 0.
Case FrictionHeldBlock(double mu);

/// A cylinder standing on a box, its axis `offset` from the box's edge (negative: inside).
Case CylinderOnBox(double offset);

/// A single box on the ground, as a mesh (`as_mesh`) or a primitive, its centre of mass `offset`
/// beyond the edge of a lower box.
Case BoxOnBox(double offset, bool as_mesh);

/// A harmonic stack of four books with overhangs scaled by `factor` (< 1 stable, > 1 unstable).
Case HarmonicStack(double factor);

/// How the level under test of a Jenga tower (level levels / 2, counting from 0 at the bottom)
/// is left.
enum class JengaLevel { kFull, kMiddleOnly, kOneSide, kBothSides };

/// A Jenga tower: three 75 x 25 x 15 mm blocks per level (600 kg/m^3, friction 0.5), levels
/// crossed, neighbours in a level touching with zero gap, as a real tower stands. `swapped`:
/// the crossed levels are 25 x 75 boxes without rotation; otherwise they are 75 x 25 boxes turned
/// a quarter turn about z, and the tower stands off the origin. Truth: stable, unless the level
/// under test keeps one side block only: the load above then acts 12.5 mm outside it.
Case JengaTower(int levels, JengaLevel level, bool swapped);

/// A semicircular masonry arch of `voussoirs` stone wedges (mean radius 1 m, depth 0.5 m,
/// 2500 kg/m^3, friction 0.9, so that it cannot slide) springing from two fixed abutments, its
/// thickness `heyman_factor` times Heyman's minimum for a semicircle (t / R = 0.1075). Truth:
/// stable above 1, a four-hinge mechanism below.
Case MasonryArch(int voussoirs, double heyman_factor);

/// What is taken out of a running-bond brick wall.
enum class WallRemoval { kNone, kTopBrick, kBottomEndBrick, kTwoBottomBricks };

/// A running-bond wall of three rows of 200 x 100 x 60 mm bricks (1800 kg/m^3, friction 0.6),
/// `per_row` bricks in the bottom and top rows and half bricks at the ends of the middle row, all
/// touching with zero gap. Truth, with no knife edge: whole, or without a top brick, it stands;
/// without the bottom row's end brick, the half brick above has nothing under it; without two
/// neighbouring bottom bricks, the middle-row brick over their joint has nothing under it.
/// `rows` (default 3) stacks more courses, every other one offset by half a brick.
Case BrickWall(int per_row, WallRemoval removal, int rows = 3);

/// Packed structures: Jenga towers of 6, 12 and 18 levels, each level kind, both styles
/// (`max_levels` bounds the towers, for quick runs), running-bond walls of 10 and 16 bricks with
/// each removal, and arches of 11, 13 and 17 voussoirs at 0.7
/// and 1.4 of the minimum thickness.
std::vector<Case> PackedCases(int max_levels = 18);

/// Every family in the suite: `random_count` random towers from `seed0`, plus the fixed cases.
/// `large_count` more random towers are built at ten times the size (metre blocks, tonnes).
std::vector<Case> AllCases(int random_count, uint32_t seed0 = 1, int large_count = 0);

}  // namespace dismantle::testing
