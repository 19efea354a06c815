#pragma once
// The contact geometry of every body of a scene, prepared once and shared read-only by all
// stability checks: convex pieces and spheres in body frames.

#include <memory>
#include <vector>

#include <Eigen/Core>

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

/// Builds the contact geometry of a validated scene. Errors: kInvalidArgument (naming the body's
/// shape by JSON pointer) when a mesh cannot be made convex or decomposed.
Result<std::shared_ptr<const SceneGeometry>> BuildSceneGeometry(
    const Scene& scene, const GeometryOptions& options = {});

}  // namespace dismantle
