#pragma once
// The volume of a point set's convex hull, without building a polytope: the inner loop of the
// convex decomposition, which weighs every candidate cut by the hull volumes of its two sides.

#include <optional>
#include <vector>

#include <Eigen/Core>

namespace dismantle {

/// Volume of the convex hull of `points` by an incremental (quickhull) construction of a
/// triangulated hull, where a point within `tolerance` of a face counts as inside it. Returns
/// nullopt, rather than a guess, when the points are degenerate (fewer than 4, or flat within
/// `tolerance`) or when the construction meets a configuration it does not handle
/// (a visible region whose horizon is not one simple loop); the caller then falls back to
/// qhull. Deterministic.
std::optional<double> QuickHullVolume(const std::vector<Eigen::Vector3d>& points, double tolerance);

}  // namespace dismantle
