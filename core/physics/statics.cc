// The static-equilibrium certificate (statics.h): the program is built from the contact model's
// manifolds at the given poses and solved with COIN-OR Clp, whose headers stay in this file.
#include "core/physics/statics.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <ClpSimplex.hpp>
#include <CoinError.hpp>

#include "core/physics/body_model.h"
#include "core/physics/contact_model.h"

namespace dismantle {
namespace {

using Eigen::Vector3d;

// Rows per free body: force x, y, z, then torque about its centre of mass x, y, z.
constexpr int kRowsPerBody = 6;
// A body smaller than this is a sliver; its torque rows are scaled by this length at least, m.
constexpr double kSmallestSize = 1e-4;
// The two slacks of every row cost 1 each: the optimum is the total imbalance.
constexpr double kSlackCost = 1.0;
constexpr double kPi = 3.14159265358979323846;
constexpr double kUnbounded = std::numeric_limits<double>::infinity();
// How far a row price may let a column gain (cost - a . y) and still count as dual feasible.
// The generators' magnitudes are unbounded, so this is not a proof margin but the solver's own
// scale of rounding; a program whose imbalance is real has prices far inside it.
constexpr double kDualTolerance = 1e-9;

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Two unit tangents completing the normal n to an orthonormal frame.
void Tangents(const Vector3d& n, Vector3d* t1, Vector3d* t2) {
  const Vector3d helper = std::abs(n.x()) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY();
  *t1 = n.cross(helper).normalized();
  *t2 = n.cross(*t1);
}

// Appends columns to the program one at a time (compressed columns).
class ColumnWriter {
 public:
  explicit ColumnWriter(StaticsProblem* problem) : problem_(problem) {
    problem_->column_start.assign(1, 0);
  }
  void Begin(double cost, double lower, double upper) {
    problem_->cost.push_back(cost);
    problem_->col_lower.push_back(lower);
    problem_->col_upper.push_back(upper);
  }
  void Entry(int row, double value) {
    if (value == 0.0) return;
    problem_->entry_row.push_back(row);
    problem_->entry_value.push_back(value);
  }
  void End() {
    problem_->column_start.push_back(static_cast<int>(problem_->entry_row.size()));
    ++problem_->columns;
  }

 private:
  StaticsProblem* problem_;
};

// A lower bound on the program's optimum from row prices y (weak duality), or -infinity when y
// is not dual feasible within kDualTolerance: every column must have cost - a . y >= 0.
double DualBound(const StaticsProblem& problem, const double* y) {
  for (int c = 0; c < problem.columns; ++c) {
    double price = 0.0;
    for (int e = problem.column_start[c]; e < problem.column_start[c + 1]; ++e)
      price += problem.entry_value[e] * y[problem.entry_row[e]];
    if (problem.cost[c] - price < -kDualTolerance) return -kUnbounded;
  }
  double bound = 0.0;
  for (int r = 0; r < problem.rows; ++r)
    bound += problem.rhs[r] * y[r];
  return bound;
}

}  // namespace

StaticsProblem BuildStaticsProblem(const Scene& scene, const SceneGeometry& geometry, uint64_t mask,
                                   const StabilityOptions& options) {
  StaticsProblem problem;
  const std::vector<BodyModel> bodies = MakeBodyModels(scene, geometry, mask, options);
  const std::vector<BodyPose> poses = GivenPoses(bodies);
  const double g = scene.gravity.norm();
  const double reference_length = ReferenceLength(geometry);

  // Row blocks of the free bodies, and the scales: forces in units of the total weight W, each
  // body's rows divided by its share of W (and by its size for torques).
  std::vector<int> block(bodies.size(), -1);
  double total_weight = 0.0;
  for (size_t k = 0; k < bodies.size(); ++k) {
    if (bodies[k].fixed) continue;
    block[k] = static_cast<int>(problem.free_bodies.size());
    problem.free_bodies.push_back(bodies[k].scene_index);
    total_weight += bodies[k].mass * g;
  }
  problem.rows = kRowsPerBody * static_cast<int>(problem.free_bodies.size());
  problem.rhs.assign(problem.rows, 0.0);
  ColumnWriter out(&problem);
  if (problem.rows == 0 || !(total_weight > 0.0)) return problem;
  std::vector<double> force_scale(bodies.size(), 0.0), torque_scale(bodies.size(), 0.0);
  std::vector<Vector3d> com(bodies.size(), Vector3d::Zero());
  const Vector3d down = scene.gravity / g;
  for (size_t k = 0; k < bodies.size(); ++k) {
    if (block[k] < 0) continue;
    const double share = bodies[k].mass * g / total_weight;
    force_scale[k] = 1.0 / share;
    torque_scale[k] = 1.0 / (share * std::max(bodies[k].geometry->size, kSmallestSize));
    com[k] = poses[k].R * bodies[k].p_BoBcm + poses[k].p;
    // Contact forces (units of W) balance the weight: sum f / share = -(m g / W) / share.
    for (int r = 0; r < 3; ++r)
      problem.rhs[kRowsPerBody * block[k] + r] = -down[r];
  }

  // One column per pyramid generator at every contact point within the margin. The force on B
  // (the pair's second body; the body itself against the ground) from A is lambda times the
  // generator, and A gets its opposite; fixed bodies and the ground take any reaction.
  // The simulation's manifold, but every point within the margin of touching is kept.
  ContactParams params = MakeContactParams(scene, options, reference_length);
  params.tolerance = -kStaticsMarginFraction * reference_length;
  ContactModel contacts(params);
  std::vector<ContactPoint> points;
  const double spread = 1.0 / std::cos(kPi / kFrictionPyramidSides);
  auto add_force = [&](size_t k, const Vector3d& p, const Vector3d& f, double sign) {
    if (block[k] < 0) return;
    const int row = kRowsPerBody * block[k];
    const Vector3d torque = (p - com[k]).cross(f);
    for (int r = 0; r < 3; ++r) {
      out.Entry(row + r, sign * f[r] * force_scale[k]);
      out.Entry(row + 3 + r, sign * torque[r] * torque_scale[k]);
    }
  };
  for (size_t i = 0; i < bodies.size(); ++i) {
    for (size_t j = i; j < bodies.size(); ++j) {
      if (block[i] < 0 && block[j] < 0) continue;
      contacts.ComputePoints(bodies, poses, i, j, &points);
      if (points.empty()) continue;
      const double mu = i == j ? std::sqrt(bodies[i].friction * scene.ground.friction)
                               : std::sqrt(bodies[i].friction * bodies[j].friction);
      const int sides = mu > 0.0 ? kFrictionPyramidSides : 1;
      for (const ContactPoint& c : points) {
        ++problem.contact_points;
        Vector3d t1, t2;
        Tangents(c.normal, &t1, &t2);
        for (int s = 0; s < sides; ++s) {
          const double angle = 2.0 * kPi * s / sides;
          const Vector3d generator =
              c.normal + (mu * spread) * (std::cos(angle) * t1 + std::sin(angle) * t2);
          out.Begin(0.0, 0.0, kUnbounded);
          if (i == j) {
            add_force(i, c.point, generator, 1.0);
          } else {
            add_force(i, c.point, generator, -1.0);
            add_force(j, c.point, generator, 1.0);
          }
          out.End();
        }
      }
    }
  }
  // The slacks: row r gets +s and -s.
  for (int r = 0; r < problem.rows; ++r) {
    for (double sign : {1.0, -1.0}) {
      out.Begin(kSlackCost, 0.0, kUnbounded);
      out.Entry(r, sign);
      out.End();
    }
  }
  return problem;
}

Result<StaticsResult> CheckStatics(const Scene& scene, const SceneGeometry& geometry, uint64_t mask,
                                   const StabilityOptions& options) {
  if (geometry.bodies.size() != scene.bodies.size()) {
    return Fail(ErrorCode::kInvalidArgument, "geometry does not belong to the scene");
  }
  const auto start = std::chrono::steady_clock::now();
  StaticsResult result;
  const StaticsProblem problem = BuildStaticsProblem(scene, geometry, mask, options);
  result.rows = problem.rows;
  result.columns = problem.columns;
  result.contact_points = problem.contact_points;
  // No free body, or no weight: zero forces balance everything.
  if (problem.rows == 0 || scene.gravity.norm() == 0.0) {
    result.outcome = StaticsOutcome::kFeasible;
    result.seconds = SecondsSince(start);
    return result;
  }
  // Clp's infinity is COIN_DBL_MAX.
  std::vector<double> upper = problem.col_upper;
  for (double& u : upper)
    if (std::isinf(u)) u = COIN_DBL_MAX;
  // Scaled first (faster); Clp may call that optimal when the unscaled problem is not quite
  // (secondary status: seen on a 16-gon cylinder on the ground, an imbalance of 0.015 that is
  // not there), so an imbalance counts only with its dual bound, and is tried unscaled once.
  std::string complaint;
  for (bool scaled : {true, false}) {
    try {
      ClpSimplex model;
      model.setLogLevel(0);
      if (!scaled) model.scaling(0);
      model.loadProblem(problem.columns, problem.rows, problem.column_start.data(),
                        problem.entry_row.data(), problem.entry_value.data(),
                        problem.col_lower.data(), upper.data(), problem.cost.data(),
                        problem.rhs.data(), problem.rhs.data());
      model.dual();
      if (model.status() != 0) {
        complaint = "Clp status " + std::to_string(model.status());
        continue;
      }
      // A small optimum is feasible whatever the solver's doubts: the simulation decides.
      result.residual = model.objectiveValue();
      if (result.residual <= kStaticsResidualThreshold) {
        result.outcome = StaticsOutcome::kFeasible;
        break;
      }
      // Believe an imbalance only with its dual bound: row prices y with |y| <= 1 (the slacks)
      // and no generator gaining (a . y <= 0) bound every imbalance below by rhs . y.
      const double bound = DualBound(problem, model.dualRowSolution());
      if (!(bound > kStaticsResidualThreshold)) {
        complaint = "Clp's optimum " + std::to_string(result.residual) + " without a dual bound";
        continue;
      }
      result.outcome = StaticsOutcome::kInfeasible;
      result.residual = bound;
      // The slacks are the last 2 x rows columns, in row order.
      const double* x = model.primalColumnSolution();
      const int first_slack = problem.columns - 2 * problem.rows;
      for (size_t b = 0; b < problem.free_bodies.size(); ++b) {
        double imbalance = 0.0;
        for (int r = 0; r < kRowsPerBody; ++r) {
          const int row = kRowsPerBody * static_cast<int>(b) + r;
          imbalance += x[first_slack + 2 * row] + x[first_slack + 2 * row + 1];
        }
        if (imbalance > kStaticsResidualThreshold / problem.free_bodies.size())
          result.unbalanced.push_back(problem.free_bodies[b]);
      }
      break;
    } catch (const CoinError& e) {
      complaint = "Clp: " + e.message();
    }
  }
  if (result.outcome == StaticsOutcome::kUndecided) result.detail = complaint;
  result.seconds = SecondsSince(start);
  return result;
}

}  // namespace dismantle
