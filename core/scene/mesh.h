#pragma once
// Triangle meshes: the vertex/index representation and its parsers (OBJ, STL ASCII and binary).
// Parsers take bytes, not paths: core does no file I/O.

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/common/error.h"

namespace dismantle {

/// An indexed triangle mesh in its own frame. Triangles are counter-clockwise seen from outside.
struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> triangles;
};

/// Facts about a mesh that decide whether mass properties can be computed from it.
struct MeshReport {
  int triangles = 0;
  int degenerate_triangles = 0;  ///< zero-area triangles (area below 1e-12 of bbox diagonal^2)
  int boundary_edges = 0;        ///< edges used by exactly one triangle
  int non_manifold_edges = 0;    ///< edges used by more than two triangles
  int inconsistent_edges = 0;    ///< edges traversed twice in the same direction
  double signed_volume = 0.0;    ///< positive for a closed, outward-oriented mesh
  bool watertight = false;       ///< closed, manifold and consistently oriented
  int first_degenerate = -1;     ///< index of the first zero-area triangle, or -1
};

/// Checks indices and degeneracy, and measures closedness and orientation.
/// Errors: kInvalidArgument naming `pointer` + "/triangles/i/j" or "/vertices/i/j".
Result<MeshReport> AnalyzeMesh(const TriangleMesh& mesh, const std::string& pointer = "");

/// What a parser may build, checked while it parses (a file over a limit stops at the record
/// that crosses it, before it costs the memory). A mesh needs at most three vertices per
/// triangle, so a file may list at most 3 x max_triangles vertices. Negative: no limit.
struct MeshLimits {
  int64_t max_triangles = -1;
};

/// Parses Wavefront OBJ text (v and f records; polygons are fan-triangulated; negative indices
/// allowed; other records ignored). Errors: kInvalidArgument with the line number, also for a
/// file over `limits`.
Result<TriangleMesh> ParseObj(std::string_view text, const MeshLimits& limits = {});

/// Removes the vertices no triangle uses and renumbers the triangles (order kept). They carry
/// no geometry, would widen the convex hull, and cost memory: a 4 MB OBJ of a tetrahedron and
/// 500,000 stray vertices becomes 4 triangles and 4 vertices. ParseObj calls it.
void DropUnusedVertices(TriangleMesh* mesh);

/// Parses STL, ASCII or binary (detected by the "solid" header and the binary size rule).
/// Coincident vertices are merged so that the mesh is indexed.
Result<TriangleMesh> ParseStl(std::string_view bytes, const MeshLimits& limits = {});

/// Parses OBJ or STL, chosen by `format` ("obj", "stl") or, when empty, by sniffing the bytes.
Result<TriangleMesh> ParseMesh(std::string_view bytes, std::string_view format = "",
                               const MeshLimits& limits = {});

}  // namespace dismantle
