#include "core/geometry/convex_polytope.h"

namespace dismantle {

// Placeholder until the hull and decomposition land: the geometry helper replaces this file.
Result<ConvexPolytope> ConvexHull(const std::vector<Eigen::Vector3d>& points) {
  (void)points;
  return Fail(ErrorCode::kUnimplemented, "convex hull not implemented yet");
}

Result<std::vector<ConvexPolytope>> DecomposeConvex(const TriangleMesh& mesh,
                                                    const DecompositionOptions& options) {
  (void)mesh;
  (void)options;
  return Fail(ErrorCode::kUnimplemented, "convex decomposition not implemented yet");
}

}  // namespace dismantle
