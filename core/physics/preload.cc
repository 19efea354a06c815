#include "core/physics/preload.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <tuple>

#include <Eigen/Dense>

namespace dismantle {

std::vector<double> PreloadSinks(const std::vector<BodyModel>& bodies,
                                 const std::vector<BodyPose>& poses, double per_level) {
  std::vector<double> sink(bodies.size(), 0.0);
  if (per_level <= 0.0) return sink;
  std::vector<size_t> order(bodies.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t x, size_t y) {
    return poses[x].center.z() < poses[y].center.z();
  });
  std::vector<int> level(bodies.size(), 0);
  for (size_t r = 0; r < order.size(); ++r) {
    const size_t k = order[r];
    if (bodies[k].fixed) continue;
    int below = 0;
    const auto [b_lo, b_hi] = WorldBox(bodies[k], poses[k]);
    const double sliver = kSupportSliver * bodies[k].geometry->size;
    for (size_t s = 0; s < r; ++s) {
      const size_t o = order[s];
      const auto [o_lo, o_hi] = WorldBox(bodies[o], poses[o]);
      const bool stacked = std::abs(o_hi.z() - b_lo.z()) <= sliver;
      const bool overlap =
          o_lo.x() < b_hi.x() && b_lo.x() < o_hi.x() && o_lo.y() < b_hi.y() && b_lo.y() < o_hi.y();
      if (stacked && overlap) below = std::max(below, level[o]);
    }
    level[k] = below + 1;
    sink[k] = per_level * level[k];
  }
  return sink;
}

std::vector<double> EquilibriumSinks(const std::vector<BodyModel>& bodies,
                                     const std::vector<BodyPose>& poses,
                                     const ContactParams& params, const Eigen::Vector3d& gravity,
                                     const std::vector<double>& probe) {
  const double g = gravity.norm();
  if (g <= 0.0 || gravity.head<2>().norm() > 1e-9 * g || gravity.z() >= 0.0) return probe;
  const size_t n = bodies.size();
  double largest = 0.0;
  for (double s : probe)
    largest = std::max(largest, s);
  if (largest <= 0.0) return probe;
  // The free bodies, numbered for the system.
  std::vector<int> row(n, -1);
  int free_count = 0;
  for (size_t k = 0; k < n; ++k) {
    if (!bodies[k].fixed) row[k] = free_count++;
  }
  // The probe poses: every body moved down by its probe sink.
  std::vector<BodyPose> probed = poses;
  for (size_t k = 0; k < n; ++k) {
    if (bodies[k].fixed || probe[k] == 0.0) continue;
    BodyPose& pose = probed[k];
    MoveBody(bodies[k], pose.R, pose.p - Eigen::Vector3d(0, 0, probe[k]), &pose);
  }
  // A contact counts as vertical when |n_z| is at least this (about 25 degrees).
  constexpr double kVertical = 0.9;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(free_count, free_count);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(free_count);
  ContactModel contacts(params);
  std::vector<ContactPoint> points;
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i; j < n; ++j) {
      if (i == j && (bodies[i].fixed || !params.ground)) continue;
      if (i != j && bodies[i].fixed && bodies[j].fixed) continue;
      contacts.ComputePoints(bodies, probed, i, j, &points);
      // Stiffness of the pair along z per unit of relative sink, and which body is on top.
      double up = 0.0, down = 0.0;  // weights with B (j, or i on the ground) above / below A
      for (const ContactPoint& c : points) {
        if (c.normal.z() >= kVertical) up += c.weight * c.normal.z();
        if (c.normal.z() <= -kVertical) down -= c.weight * c.normal.z();
      }
      if (up == 0.0 && down == 0.0) continue;
      if (i == j) {  // the ground below body i: normal from the ground up
        const double k = bodies[i].stiffness * up;
        A(row[i], row[i]) += k;
        continue;
      }
      const double k = std::max(bodies[i].stiffness, bodies[j].stiffness);
      // For each side the upper body's sink minus the lower one's is the added depth.
      for (const auto& [stiff, upper, lower] :
           {std::make_tuple(k * up, j, i), std::make_tuple(k * down, i, j)}) {
        if (stiff == 0.0) continue;
        const int ru = row[upper], rl = row[lower];
        if (ru >= 0) A(ru, ru) += stiff;
        if (rl >= 0) A(rl, rl) += stiff;
        if (ru >= 0 && rl >= 0) {
          A(ru, rl) -= stiff;
          A(rl, ru) -= stiff;
        }
      }
    }
  }
  for (size_t k = 0; k < n; ++k) {
    if (row[k] < 0) continue;
    if (A(row[k], row[k]) <= 0.0) return probe;  // held by friction or nothing: no vertical balance
    b[row[k]] = bodies[k].mass * g;
  }
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return probe;
  const Eigen::VectorXd x = ldlt.solve(b);
  std::vector<double> sinks(n, 0.0);
  for (size_t k = 0; k < n; ++k) {
    if (row[k] < 0) continue;
    const double s = x[row[k]];
    if (!std::isfinite(s)) return probe;
    sinks[k] = std::clamp(s, 0.0, 4.0 * largest);
  }
  return sinks;
}

}  // namespace dismantle
