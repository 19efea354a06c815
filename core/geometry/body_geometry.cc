#include "core/geometry/body_geometry.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

namespace dismantle {
namespace {

// Simplified convex pieces of each mesh already decomposed while building one scene, in the
// mesh's frame, by MeshKey.
using PieceMemo = std::map<std::string, std::vector<ConvexPolytope>>;

// Names the mesh a shape uses: its stored id or file with the scale (both are immutable for the
// scene's lifetime), else the loaded mesh itself.
std::string MeshKey(const MeshShape& mesh) {
  char scale[32];
  std::snprintf(scale, sizeof(scale), "%.17g", mesh.scale);
  if (!mesh.mesh_id.empty()) return "id:" + mesh.mesh_id + "@" + scale;
  if (!mesh.file.empty()) return "file:" + mesh.file + "@" + scale;
  char address[32];
  std::snprintf(address, sizeof(address), "%p", static_cast<const void*>(mesh.mesh.get()));
  return std::string("loaded:") + address;
}

// Appends the contact geometry of one primitive, posed at X_BP in the body frame.
Result<bool> AddPrimitive(const PrimitiveShape& shape, const Pose& X_BP,
                          const GeometryOptions& options, const std::string& pointer,
                          const CancelToken& cancel, PieceMemo* memo, BodyGeometry* out) {
  auto place = [&X_BP](ConvexPolytope poly) {
    std::vector<Eigen::Vector3d> v;
    v.reserve(poly.vertices.size());
    for (const Eigen::Vector3d& p : poly.vertices)
      v.push_back(X_BP * p);
    std::vector<std::vector<int>> f;
    for (ConvexPolytope::Face& face : poly.faces)
      f.push_back(std::move(face.loop));
    return MakePolytope(std::move(v), std::move(f));
  };
  if (const auto* box = std::get_if<BoxShape>(&shape)) {
    out->pieces.push_back(place(MakeBoxPolytope(box->size)));
  } else if (const auto* sphere = std::get_if<SphereShape>(&shape)) {
    out->spheres.push_back(BodySphere{X_BP.p, sphere->radius});
  } else if (const auto* cyl = std::get_if<CylinderShape>(&shape)) {
    out->pieces.push_back(
        place(MakeCylinderPolytope(cyl->radius, cyl->length, options.cylinder_sides)));
  } else if (const auto* mesh = std::get_if<MeshShape>(&shape)) {
    if (!mesh->mesh) return FailField(pointer, "mesh is not resolved");
    const std::string key = MeshKey(*mesh);
    auto found = memo->find(key);
    if (found == memo->end()) {
      auto pieces = DecomposeConvex(*mesh->mesh, options.decomposition, cancel);
      if (!pieces && pieces.error().code == ErrorCode::kCancelled) {
        return tl::unexpected(pieces.error());
      }
      if (!pieces) {
        return FailField(pointer,
                         "cannot build convex contact geometry: " + pieces.error().message);
      }
      std::vector<ConvexPolytope> simplified;
      for (ConvexPolytope& piece : *pieces) {
        auto simple = SimplifyPolytope(piece, options.simplify_angle_deg * M_PI / 180.0);
        simplified.push_back(simple ? std::move(*simple) : std::move(piece));
      }
      found = memo->emplace(key, std::move(simplified)).first;
    }
    for (const ConvexPolytope& piece : found->second)
      out->pieces.push_back(place(piece));
  }
  return true;
}

}  // namespace

Result<std::shared_ptr<const SceneGeometry>> BuildSceneGeometry(const Scene& scene,
                                                                const GeometryOptions& options,
                                                                const CancelToken& cancel) {
  auto geometry = std::make_shared<SceneGeometry>();
  geometry->bodies.resize(scene.bodies.size());
  std::vector<FieldViolation> violations;
  PieceMemo memo;
  for (size_t i = 0; i < scene.bodies.size(); ++i) {
    const Body& body = scene.bodies[i];
    BodyGeometry& out = geometry->bodies[i];
    const std::string pointer = "/bodies/" + std::to_string(i) + "/shape";
    Result<bool> added = true;
    if (const auto* compound = std::get_if<CompoundShape>(&body.shape)) {
      for (size_t k = 0; k < compound->parts.size() && added; ++k) {
        added =
            AddPrimitive(compound->parts[k].shape, compound->parts[k].X_BP, options,
                         pointer + "/parts/" + std::to_string(k) + "/shape", cancel, &memo, &out);
      }
    } else {
      PrimitiveShape primitive;
      std::visit(
          [&primitive](const auto& s) {
            using S = std::decay_t<decltype(s)>;
            if constexpr (!std::is_same_v<S, CompoundShape>) primitive = s;
          },
          body.shape);
      added = AddPrimitive(primitive, Pose{}, options, pointer, cancel, &memo, &out);
    }
    if (!added && added.error().code == ErrorCode::kCancelled) return tl::unexpected(added.error());
    if (!added) {
      for (FieldViolation& v : added.error().violations)
        violations.push_back(std::move(v));
      continue;
    }
    // Bounding box, then the bounding sphere about its centre.
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    for (const ConvexPolytope& piece : out.pieces) {
      for (const Eigen::Vector3d& v : piece.vertices) {
        lo = lo.cwiseMin(v);
        hi = hi.cwiseMax(v);
      }
    }
    for (const BodySphere& s : out.spheres) {
      lo = lo.cwiseMin(s.center - Eigen::Vector3d::Constant(s.radius));
      hi = hi.cwiseMax(s.center + Eigen::Vector3d::Constant(s.radius));
    }
    out.center = 0.5 * (lo + hi);
    out.size = (hi - lo).maxCoeff();
    out.radius = 0.0;
    for (const ConvexPolytope& piece : out.pieces) {
      for (const Eigen::Vector3d& v : piece.vertices) {
        out.radius = std::max(out.radius, (v - out.center).norm());
      }
    }
    for (const BodySphere& s : out.spheres) {
      out.radius = std::max(out.radius, (s.center - out.center).norm() + s.radius);
    }
  }
  if (!violations.empty()) {
    return Fail(ErrorCode::kInvalidArgument, "contact geometry failed", std::move(violations));
  }
  return std::shared_ptr<const SceneGeometry>(std::move(geometry));
}

std::string GeometryOptionsKey(const GeometryOptions& options) {
  // %.17g: every double round-trips, so equal keys mean equal options.
  char key[256];
  std::snprintf(key, sizeof(key),
                "geometry-v%d cylinder_sides=%d simplify_angle_deg=%.17g "
                "convexity_tolerance=%.17g max_pieces=%d max_concavity=%.17g",
                kGeometryAlgorithmVersion, options.cylinder_sides, options.simplify_angle_deg,
                options.decomposition.convexity_tolerance, options.decomposition.max_pieces,
                options.decomposition.max_concavity);
  return key;
}

size_t SceneGeometryBytes(const SceneGeometry& geometry) {
  size_t bytes = sizeof(SceneGeometry) + geometry.bodies.capacity() * sizeof(BodyGeometry);
  for (const BodyGeometry& body : geometry.bodies) {
    bytes += body.spheres.capacity() * sizeof(BodySphere);
    bytes += body.pieces.capacity() * sizeof(ConvexPolytope);
    for (const ConvexPolytope& piece : body.pieces) {
      bytes += piece.vertices.capacity() * sizeof(Eigen::Vector3d);
      bytes += piece.edges.capacity() * sizeof(std::array<int, 2>);
      bytes += piece.faces.capacity() * sizeof(ConvexPolytope::Face);
      for (const ConvexPolytope::Face& face : piece.faces)
        bytes += face.loop.capacity() * sizeof(int);
    }
  }
  return bytes;
}

}  // namespace dismantle
