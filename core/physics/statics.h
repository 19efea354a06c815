#pragma once
// The static-equilibrium certificate: a linear program over contact forces at the given poses,
// solved before any simulation. Its friction cones are *outer* polyhedral approximations and
// its contact points include every pair closer than a margin, so that when no force
// distribution balances gravity the configuration is proved unstable. A feasible program
// proves nothing (an equilibrium that exists need not be the one the bodies reach), so feasible
// configurations are still simulated. Pure C++: the LP solver's headers stay in statics.cc.

#include <cstdint>
#include <string>
#include <vector>

#include "core/common/error.h"
#include "core/geometry/body_geometry.h"
#include "core/physics/stability.h"
#include "core/scene/scene.h"

namespace dismantle {

/// Sides of the pyramid that replaces each Coulomb cone. Its cross-section at unit normal force
/// is the regular polygon *circumscribing* the friction circle (inradius mu, so its vertices sit
/// at mu / cos(pi / sides)): every force the cone allows the pyramid allows as well.
constexpr int kFrictionPyramidSides = 8;
/// Contact points are gathered from every pair closer than this fraction of the scene's
/// reference length (flush faces touch at depth 0, and a point the simulation could load must
/// not be missing: extra points only make the program more feasible).
constexpr double kStaticsMarginFraction = 0.01;
/// The program is called infeasible only when the smallest total imbalance it can reach, in
/// units of each body's weight (forces) and weight times size (torques), exceeds this: far
/// above the solver's tolerances, and below any imbalance the test families call a fall.
constexpr double kStaticsResidualThreshold = 1e-3;

/// The linear program of one configuration: minimise cost . x subject to A x = rhs and
/// col_lower <= x <= col_upper (infinite: unbounded). Columns are the pyramid generators'
/// magnitudes at every contact point (in units of the configuration's total weight) and a positive
/// and a negative slack per row; rows are the force and torque balance of every free body, scaled
/// by its weight and by its weight times its size. The optimum is the smallest total imbalance.
struct StaticsProblem {
  int rows = 0;
  int columns = 0;
  std::vector<double> cost, col_lower, col_upper;  ///< per column
  std::vector<double> rhs;                         ///< per row (equalities)
  /// The constraint matrix in compressed columns: column c's entries are
  /// [column_start[c], column_start[c + 1]).
  std::vector<int> column_start, entry_row;
  std::vector<double> entry_value;
  int contact_points = 0;
  std::vector<int> free_bodies;  ///< scene indices, 6 rows each, in row order
};

/// The certificate's answer.
enum class StaticsOutcome {
  kFeasible,    ///< some contact forces balance every body: the simulation decides
  kInfeasible,  ///< no contact forces balance them: unstable
  kUndecided,   ///< the solver failed: never a verdict
};

struct StaticsResult {
  StaticsOutcome outcome = StaticsOutcome::kUndecided;
  double residual = 0.0;  ///< the smallest total imbalance (see StaticsProblem)
  /// Scene indices of the bodies left with an imbalance above the threshold (infeasible), or
  /// the solver's complaint (undecided).
  std::vector<int> unbalanced;
  std::string detail;
  int rows = 0, columns = 0, contact_points = 0;
  double seconds = 0.0;  ///< building and solving
};

/// Builds the program of configuration `mask` (bit i = body index i; fixed bodies always
/// present, as supports with the ground) at the given poses.
StaticsProblem BuildStaticsProblem(const Scene& scene, const SceneGeometry& geometry, uint64_t mask,
                                   const StabilityOptions& options);

/// Builds and solves the program of configuration `mask`. Errors: kInvalidArgument when the
/// geometry does not belong to the scene. A solver failure is a kUndecided result, not an
/// error.
Result<StaticsResult> CheckStatics(const Scene& scene, const SceneGeometry& geometry, uint64_t mask,
                                   const StabilityOptions& options);

}  // namespace dismantle
