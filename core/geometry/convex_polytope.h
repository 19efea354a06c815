#pragma once
// Convex polytopes in a body frame: the collision representation of the contact model.
// Pure Eigen, C++17-clean (the Simbody contact force reads it).

#include <array>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/scene/mesh.h"

namespace dismantle {

/// A closed convex polytope. Faces are planar convex polygons whose vertex loops run
/// counter-clockwise seen from outside; coplanar triangles are merged into one face.
struct ConvexPolytope {
  struct Face {
    std::vector<int> loop;   ///< vertex indices, counter-clockwise seen from outside
    Eigen::Vector3d normal;  ///< outward unit normal
    double offset = 0.0;     ///< normal . x = offset on the face plane
  };
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Face> faces;
  std::vector<std::array<int, 2>> edges;               ///< unique undirected edges
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  ///< mean of the vertices
  double radius = 0.0;                                 ///< max distance of a vertex from `centroid`
};

/// The box with full edge lengths `size` centred at the origin.
ConvexPolytope MakeBoxPolytope(const Eigen::Vector3d& size);

/// An n-gon prism approximating a cylinder with its axis along z, centred at the origin. The
/// polygon's vertices lie on the circle; `sides` >= 3.
ConvexPolytope MakeCylinderPolytope(double radius, double length, int sides);

/// Builds a polytope from its vertices and faces (each face a CCW loop); computes normals,
/// offsets, edges, centroid and radius.
ConvexPolytope MakePolytope(std::vector<Eigen::Vector3d> vertices,
                            std::vector<std::vector<int>> faces);

/// The convex hull of `points` with coplanar facets merged into polygon faces (angular
/// tolerance 1e-6 rad-ish, distance tolerance relative to the extent).
/// Errors: kInvalidArgument if the points are degenerate (fewer than 4, or coplanar).
Result<ConvexPolytope> ConvexHull(const std::vector<Eigen::Vector3d>& points);

/// An outer approximation of `polytope` with fewer faces: a face whose normal is within
/// `angle_rad` of a larger face's and whose vertices lie within `relative_tolerance` x radius
/// outside that face's plane is merged into it (larger faces keep their exact planes).
/// Returns the input unchanged when it has 8 faces or fewer, or when the merge fails.
Result<ConvexPolytope> SimplifyPolytope(const ConvexPolytope& polytope, double angle_rad,
                                        double relative_tolerance = 2e-4);

/// Volume of a polytope (divergence theorem over its faces).
double PolytopeVolume(const ConvexPolytope& polytope);

/// Options for splitting a non-convex mesh into convex pieces.
struct DecompositionOptions {
  /// A mesh whose hull volume exceeds its own volume by at most this fraction is kept as one
  /// convex piece.
  double convexity_tolerance = 0.02;
  /// Upper bound on the number of pieces.
  int max_pieces = 64;
  /// Allowed concavity of a piece, as a fraction of the mesh's bounding-box diagonal.
  double max_concavity = 0.01;
};

/// Splits a closed mesh into convex pieces whose union approximates it: one hull when the mesh is
/// (nearly) convex, else an approximate convex decomposition. Deterministic. `cancel` is polled
/// between splits and between the candidate planes of a split.
/// Errors: kInvalidArgument for degenerate input; kInternal if the decomposition fails;
/// kCancelled when `cancel` fires.
Result<std::vector<ConvexPolytope>> DecomposeConvex(const TriangleMesh& mesh,
                                                    const DecompositionOptions& options = {},
                                                    const CancelToken& cancel = CancelToken());

}  // namespace dismantle
