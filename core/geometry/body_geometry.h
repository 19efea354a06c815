#pragma once
// The contact geometry of every body of a scene, prepared once and shared read-only by all
// stability checks: convex pieces and spheres in body frames.

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/geometry/convex_polytope.h"
#include "core/scene/scene.h"

namespace dismantle {

/// A sphere in a body frame.
struct BodySphere {
  Eigen::Vector3d center;
  double radius = 0.0;
};

/// Contact geometry of one body, in its body frame.
struct BodyGeometry {
  std::vector<ConvexPolytope> pieces;
  std::vector<BodySphere> spheres;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< centre of the bounding sphere
  double radius = 0.0;                               ///< bounding-sphere radius
  double size = 0.0;  ///< largest extent of the body's bounding box (tolerance scale)
};

/// Options for turning shapes into contact geometry.
struct GeometryOptions {
  int cylinder_sides = 16;
  /// Mesh pieces are simplified by merging face normals within this angle (0 keeps them exact):
  /// finely tessellated fillets would otherwise cost hundreds of faces per contact test.
  double simplify_angle_deg = 20.0;
  DecompositionOptions decomposition;
};

/// Contact geometry of every body of a scene, indexed like `Scene::bodies`.
struct SceneGeometry {
  std::vector<BodyGeometry> bodies;
};

/// Version of the algorithms that turn shapes into contact geometry (decomposition,
/// simplification). Part of GeometryOptionsKey, so geometry kept by an older build is not
/// reused once they change; bump it with any change of their output.
inline constexpr int kGeometryAlgorithmVersion = 3;  // 3: OBJ vertices no face uses are dropped

/// A canonical text naming every option that changes the geometry, and the algorithm version:
/// two option sets give the same key exactly when they build the same geometry. For cache keys.
std::string GeometryOptionsKey(const GeometryOptions& options);

/// Approximate heap and inline bytes of `geometry` (for memory budgets).
size_t SceneGeometryBytes(const SceneGeometry& geometry);

/// Builds the contact geometry of a validated scene. Mesh shapes that name the same mesh (same
/// mesh id, or file, and scale; or the same loaded mesh) are decomposed once. `cancel` is
/// polled inside the decompositions.
/// Errors: kInvalidArgument (naming the body's shape by JSON pointer) when a mesh cannot be made
/// convex or decomposed; kCancelled when `cancel` fires.
Result<std::shared_ptr<const SceneGeometry>> BuildSceneGeometry(
    const Scene& scene, const GeometryOptions& options = {},
    const CancelToken& cancel = CancelToken());

}  // namespace dismantle
