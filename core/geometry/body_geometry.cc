#include "core/geometry/body_geometry.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace dismantle {
namespace {

// Appends the contact geometry of one primitive, posed at X_BP in the body frame.
Result<bool> AddPrimitive(const PrimitiveShape& shape, const Pose& X_BP,
                          const GeometryOptions& options, const std::string& pointer,
                          BodyGeometry* out) {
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
    auto pieces = DecomposeConvex(*mesh->mesh, options.decomposition);
    if (!pieces) {
      return FailField(pointer, "cannot build convex contact geometry: " + pieces.error().message);
    }
    for (ConvexPolytope& piece : *pieces) {
      auto simple = SimplifyPolytope(piece, options.simplify_angle_deg * M_PI / 180.0);
      out->pieces.push_back(place(simple ? std::move(*simple) : std::move(piece)));
    }
  }
  return true;
}

}  // namespace

Result<std::shared_ptr<const SceneGeometry>> BuildSceneGeometry(const Scene& scene,
                                                                const GeometryOptions& options) {
  auto geometry = std::make_shared<SceneGeometry>();
  geometry->bodies.resize(scene.bodies.size());
  std::vector<FieldViolation> violations;
  for (size_t i = 0; i < scene.bodies.size(); ++i) {
    const Body& body = scene.bodies[i];
    BodyGeometry& out = geometry->bodies[i];
    const std::string pointer = "/bodies/" + std::to_string(i) + "/shape";
    Result<bool> added = true;
    if (const auto* compound = std::get_if<CompoundShape>(&body.shape)) {
      for (size_t k = 0; k < compound->parts.size() && added; ++k) {
        added = AddPrimitive(compound->parts[k].shape, compound->parts[k].X_BP, options,
                             pointer + "/parts/" + std::to_string(k) + "/shape", &out);
      }
    } else {
      PrimitiveShape primitive;
      std::visit(
          [&primitive](const auto& s) {
            using S = std::decay_t<decltype(s)>;
            if constexpr (!std::is_same_v<S, CompoundShape>) primitive = s;
          },
          body.shape);
      added = AddPrimitive(primitive, Pose{}, options, pointer, &out);
    }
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

}  // namespace dismantle
