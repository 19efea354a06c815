#pragma once
// Which bodies touch: the adjacency that clustering (optimization C) and removal directions use.
// Computed with FCL distance queries on the bodies' shapes.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/scene/scene.h"

namespace dismantle {

/// One pair of bodies whose surfaces are within the contact tolerance.
struct ContactPair {
  int a = 0;              ///< body index
  int b = 0;              ///< body index, a < b
  double distance = 0.0;  ///< signed: negative when the shapes overlap (depth when FCL gives it)
  Eigen::Vector3d p_Wa = Eigen::Vector3d::Zero();  ///< nearest point on a, world
  Eigen::Vector3d p_Wb = Eigen::Vector3d::Zero();  ///< nearest point on b, world
};

/// The contact graph of a scene. Adjacency masks use body indices.
struct ContactGraph {
  std::vector<uint64_t> adjacency;  ///< adjacency[i] = bodies touching body i (fixed ones too)
  uint64_t on_ground = 0;           ///< bodies touching the ground plane
  uint64_t fixed = 0;               ///< fixed bodies (never part of a cluster)
  std::vector<ContactPair> pairs;   ///< every touching pair, sorted by (a, b)
};

/// Options of the contact graph.
struct ContactGraphOptions {
  /// Surfaces closer than this are in contact; 0 means automatic: 1e-3 of the median body size,
  /// at least 1e-5 m.
  double tolerance = 0.0;
};

/// Builds the contact graph of a validated scene. `cancel` is polled between distance queries
/// (64 bodies of 64 overlapping parts are 8 million of them). Errors: kDeadlineExceeded or
/// kCancelled when `cancel` stops it (its deadline, or a Cancel()); kInternal if FCL fails.
Result<ContactGraph> BuildContactGraph(const Scene& scene, const ContactGraphOptions& options = {},
                                       const CancelToken& cancel = CancelToken());

/// The clusters of configuration `mask`: connected components of the adjacency restricted to the
/// non-fixed bodies in `mask` (fixed bodies and the ground join no cluster). Sorted by lowest bit.
std::vector<uint64_t> Clusters(const ContactGraph& graph, uint64_t mask);

}  // namespace dismantle
