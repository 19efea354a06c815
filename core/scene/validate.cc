#include "core/scene/validate.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <string>
#include <type_traits>
#include <unordered_map>
#include <unordered_set>
#include <variant>

#include <Eigen/Eigenvalues>

namespace dismantle {
namespace {

constexpr double kDefaultDensity = 1000.0;  // kg/m^3, water; used when neither is given
constexpr double kQuaternionTolerance = 1e-6;
constexpr double kInertiaSlop = 1e-6;
constexpr double kMaxFriction = 10.0;
constexpr double kMaxGravity = 1000.0;
constexpr int kMinBodyId = 0;
constexpr int kMaxBodyId = 1000000000;
constexpr size_t kMaxNameBytes = 256;
constexpr size_t kMaxParts = 64;
constexpr int kMinMeshElements = 4;

std::string Num(double x) {
  std::ostringstream out;
  out.precision(6);
  out << x;
  return out.str();
}

std::string Idx(const std::string& base, size_t i) {
  return base + "/" + std::to_string(i);
}

// Collects violations while walking the scene.
class Checker {
 public:
  explicit Checker(const SceneLimits& limits) : limits_(limits) {}

  void Add(std::string pointer, std::string detail) {
    violations_.push_back({std::move(pointer), std::move(detail)});
  }
  std::vector<FieldViolation>& violations() { return violations_; }
  const SceneLimits& limits() const { return limits_; }
  int64_t& scene_triangles() { return scene_triangles_; }

  bool Finite(double x, const std::string& pointer) {
    if (std::isfinite(x)) return true;
    Add(pointer, "expected a finite number");
    return false;
  }

  // A coordinate (position, vertex, centre of mass): finite and within max_coordinate.
  bool Coordinates(const Eigen::Vector3d& v, const std::string& pointer) {
    bool ok = true;
    for (int k = 0; k < 3; ++k) {
      const std::string p = Idx(pointer, k);
      if (!Finite(v[k], p)) {
        ok = false;
      } else if (std::abs(v[k]) > limits_.max_coordinate) {
        Add(p, "|" + Num(v[k]) + "| exceeds the coordinate limit " + Num(limits_.max_coordinate));
        ok = false;
      }
    }
    return ok;
  }

  // A shape dimension: finite, positive and within [min_size, max_size].
  bool Size(double x, const std::string& pointer) {
    if (!Finite(x, pointer)) return false;
    if (!(x > 0.0)) {
      Add(pointer, "must be positive, got " + Num(x));
      return false;
    }
    if (x < limits_.min_size || x > limits_.max_size) {
      Add(pointer,
          Num(x) + " is outside [" + Num(limits_.min_size) + ", " + Num(limits_.max_size) + "] m");
      return false;
    }
    return true;
  }

  // Validates a pose and normalises its quaternion. Returns false if the pose is unusable.
  bool CheckPose(Pose* pose, const std::string& pointer) {
    bool ok = Coordinates(pose->p, pointer + "/position");
    const Eigen::Vector4d c = pose->q.coeffs();  // x, y, z, w
    if (!c.allFinite()) {
      Add(pointer + "/orientation", "expected 4 finite numbers");
      return false;
    }
    const double norm = c.norm();
    if (!(std::abs(norm - 1.0) <= kQuaternionTolerance)) {
      Add(pointer + "/orientation",
          "quaternion norm " + Num(norm) + " is not 1 (within 1e-6); it is not normalised for you");
      return false;
    }
    // Normalise to a fixed point so that a stored scene normalises to itself again.
    for (int k = 0; k < 4; ++k) {
      const Eigen::Quaterniond next = pose->q.normalized();
      if (next.coeffs() == pose->q.coeffs()) break;
      pose->q = next;
    }
    return ok;
  }

  // Checks a mesh shape; returns its volume properties if the mesh is closed (else nullopt).
  // `explicit_inertia`: the body gives mass and inertia, so an open mesh is acceptable.
  std::optional<MassProperties> CheckMesh(const MeshShape& shape, const std::string& pointer,
                                          bool explicit_inertia) {
    // Inline meshes are addressed element by element; a referenced mesh only as its reference.
    const bool inline_mesh = shape.mesh_id.empty() && shape.file.empty();
    const std::string ref = shape.mesh_id.empty()
                                ? (shape.file.empty() ? pointer : pointer + "/file")
                                : pointer + "/mesh";
    auto at = [&](const std::string& sub, const std::string& detail) {
      if (inline_mesh) {
        Add(pointer + sub, detail);
      } else {
        Add(ref, (sub.empty() ? "" : sub.substr(1) + ": ") + detail);
      }
    };
    if (!std::isfinite(shape.scale) || !(shape.scale > 0.0)) {
      Add(pointer + "/scale", "must be a positive finite number");
      return std::nullopt;
    }
    if (!shape.mesh) {
      Add(ref, "mesh was not resolved");
      return std::nullopt;
    }
    const TriangleMesh& mesh = *shape.mesh;
    const size_t violations_before = violations_.size();
    if (mesh.vertices.size() < static_cast<size_t>(kMinMeshElements)) {
      at("/vertices",
         "a mesh needs at least 4 vertices, got " + std::to_string(mesh.vertices.size()));
    }
    if (mesh.triangles.size() < static_cast<size_t>(kMinMeshElements)) {
      at("/triangles",
         "a mesh needs at least 4 triangles, got " + std::to_string(mesh.triangles.size()));
    }
    if (mesh.triangles.size() > static_cast<size_t>(limits_.max_triangles_per_mesh)) {
      at("/triangles", std::to_string(mesh.triangles.size()) + " triangles exceed the limit " +
                           std::to_string(limits_.max_triangles_per_mesh) + " per mesh");
      return std::nullopt;  // too big to analyse
    }
    scene_triangles_ += static_cast<int64_t>(mesh.triangles.size());
    int listed = 0;
    for (size_t i = 0; i < mesh.vertices.size() && listed < 20; ++i) {
      for (int k = 0; k < 3; ++k) {
        const double x = mesh.vertices[i][k];
        const std::string sub = "/vertices/" + std::to_string(i) + "/" + std::to_string(k);
        if (!std::isfinite(x)) {
          at(sub, "expected a finite number");
          ++listed;
        } else if (std::abs(x) > limits_.max_coordinate) {
          at(sub, "|" + Num(x) + "| exceeds the coordinate limit " + Num(limits_.max_coordinate));
          ++listed;
        }
      }
    }
    if (listed > 0) return std::nullopt;
    Result<MeshReport> report = AnalyzeMesh(mesh, inline_mesh ? pointer : "");
    if (!report) {
      for (const FieldViolation& v : report.error().violations) {
        if (inline_mesh) {
          Add(v.pointer, v.detail);
        } else {
          Add(ref, v.pointer.substr(1) + ": " + v.detail);
        }
      }
      return std::nullopt;
    }
    if (report->degenerate_triangles > 0) {
      at("/triangles/" + std::to_string(report->first_degenerate),
         "zero-area triangle (" + std::to_string(report->degenerate_triangles) +
             " degenerate triangles in the mesh)");
    }
    if (violations_.size() != violations_before) return std::nullopt;
    const Eigen::Vector3d extent = BoundingExtent(mesh);
    if (extent.maxCoeff() < limits_.min_size || extent.maxCoeff() > limits_.max_size) {
      Add(inline_mesh ? pointer : ref, "mesh extent " + Num(extent.maxCoeff()) + " m is outside [" +
                                           Num(limits_.min_size) + ", " + Num(limits_.max_size) +
                                           "] m");
      return std::nullopt;
    }
    const bool closed = report->watertight && report->signed_volume > 0.0;
    if (!closed) {
      if (!explicit_inertia) {
        Add(pointer, "mesh is not a closed, outward-oriented solid (" +
                         std::to_string(report->boundary_edges) + " boundary, " +
                         std::to_string(report->non_manifold_edges) + " non-manifold, " +
                         std::to_string(report->inconsistent_edges) +
                         " inconsistent edges, signed volume " + Num(report->signed_volume) +
                         "); give the body an explicit mass and inertia to use it anyway");
      }
      return std::nullopt;
    }
    Result<MassProperties> volume = MeshVolumeProperties(mesh);
    if (!volume) {
      if (!explicit_inertia) Add(pointer, volume.error().message);
      return std::nullopt;
    }
    return *volume;
  }

  // Checks a non-compound shape and returns its volume properties when they can be computed.
  std::optional<MassProperties> CheckPrimitive(const PrimitiveShape& shape,
                                               const std::string& pointer, bool explicit_inertia) {
    if (const auto* box = std::get_if<BoxShape>(&shape)) {
      bool ok = true;
      for (int k = 0; k < 3; ++k)
        ok = Size(box->size[k], Idx(pointer + "/size", k)) && ok;
      if (!ok) return std::nullopt;
      return BoxVolumeProperties(box->size);
    }
    if (const auto* sphere = std::get_if<SphereShape>(&shape)) {
      if (!Size(sphere->radius, pointer + "/radius")) return std::nullopt;
      return SphereVolumeProperties(sphere->radius);
    }
    if (const auto* cylinder = std::get_if<CylinderShape>(&shape)) {
      const bool r = Size(cylinder->radius, pointer + "/radius");
      const bool l = Size(cylinder->length, pointer + "/length");
      if (!r || !l) return std::nullopt;
      return CylinderVolumeProperties(cylinder->radius, cylinder->length);
    }
    return CheckMesh(std::get<MeshShape>(shape), pointer, explicit_inertia);
  }

  // Checks any shape; returns nullopt when volume properties are unavailable (an invalid shape,
  // reported, or an open mesh on a body with explicit mass and inertia, accepted).
  std::optional<MassProperties> CheckShape(Shape& shape, const std::string& pointer,
                                           bool explicit_inertia) {
    if (auto* compound = std::get_if<CompoundShape>(&shape)) {
      if (compound->parts.empty() || compound->parts.size() > kMaxParts) {
        Add(pointer + "/parts",
            "a compound needs 1 to 64 parts, got " + std::to_string(compound->parts.size()));
        return std::nullopt;
      }
      // Overlapping parts are not subtracted: a region covered by two parts counts twice, so a
      // user's decomposition should tile the body rather than overlap.
      MassProperties total;
      bool all = true;
      for (size_t k = 0; k < compound->parts.size(); ++k) {
        CompoundPart& part = compound->parts[k];
        const std::string part_ptr = Idx(pointer + "/parts", k);
        const bool pose_ok = CheckPose(&part.X_BP, part_ptr + "/pose");
        std::optional<MassProperties> vol =
            CheckPrimitive(part.shape, part_ptr + "/shape", explicit_inertia);
        if (!vol || !pose_ok) {
          all = false;
          continue;
        }
        total = Combine(total, Transform(*vol, part.X_BP.q.toRotationMatrix(), part.X_BP.p));
      }
      if (!all) return std::nullopt;
      return total;
    }
    PrimitiveShape primitive;
    if (const auto* b = std::get_if<BoxShape>(&shape)) primitive = *b;
    if (const auto* s = std::get_if<SphereShape>(&shape)) primitive = *s;
    if (const auto* c = std::get_if<CylinderShape>(&shape)) primitive = *c;
    if (const auto* m = std::get_if<MeshShape>(&shape)) primitive = *m;
    return CheckPrimitive(primitive, pointer, explicit_inertia);
  }

  // Explicit inertia: finite, symmetric, positive definite, principal moments obeying the
  // triangle inequality (Simbody throws on anything else).
  bool CheckInertia(const Eigen::Matrix3d& I, const std::string& pointer) {
    // Entry pointers follow the JSON order [ixx, iyy, izz, ixy, ixz, iyz].
    static const int kRow[6] = {0, 1, 2, 0, 0, 1};
    static const int kCol[6] = {0, 1, 2, 1, 2, 2};
    bool finite = true;
    for (int k = 0; k < 6; ++k) {
      finite = Finite(I(kRow[k], kCol[k]), Idx(pointer, k)) && finite;
    }
    if (!finite || !I.allFinite()) return false;
    const double scale = I.cwiseAbs().maxCoeff();
    if ((I - I.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) {
      Add(pointer, "inertia matrix is not symmetric");
      return false;
    }
    for (int k = 0; k < 3; ++k) {
      if (!(I(k, k) > 0.0)) {
        Add(Idx(pointer, k), "principal moment must be positive, got " + Num(I(k, k)));
        return false;
      }
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(I, Eigen::EigenvaluesOnly);
    const Eigen::Vector3d m = solver.eigenvalues();  // ascending
    if (!(m[0] > 0.0)) {
      Add(pointer,
          "inertia is not positive definite (smallest principal moment " + Num(m[0]) + ")");
      return false;
    }
    // With ascending moments only m0 + m1 >= m2 can fail.
    if (m[0] + m[1] < m[2] * (1.0 - kInertiaSlop)) {
      Add(pointer, "principal moments " + Num(m[0]) + ", " + Num(m[1]) + ", " + Num(m[2]) +
                       " violate the triangle inequality (I1 + I2 >= I3)");
      return false;
    }
    return true;
  }

  static Eigen::Vector3d BoundingExtent(const TriangleMesh& mesh) {
    if (mesh.vertices.empty()) return Eigen::Vector3d::Zero();
    Eigen::Vector3d lo = mesh.vertices.front(), hi = lo;
    for (const auto& v : mesh.vertices) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
    return hi - lo;
  }

 private:
  const SceneLimits& limits_;
  std::vector<FieldViolation> violations_;
  int64_t scene_triangles_ = 0;
};

// The farthest any point of `shape` (posed by X_BS in the body frame) is from `c_B`.
double FarthestFrom(const PrimitiveShape& shape, const Pose& X_BS, const Eigen::Vector3d& c_B) {
  double r = 0.0;
  auto corners = [&](const Eigen::Vector3d& half) {
    for (int k = 0; k < 8; ++k) {
      const Eigen::Vector3d corner((k & 1) ? half.x() : -half.x(), (k & 2) ? half.y() : -half.y(),
                                   (k & 4) ? half.z() : -half.z());
      r = std::max(r, (X_BS * corner - c_B).norm());
    }
  };
  std::visit(
      [&](const auto& s) {
        using S = std::decay_t<decltype(s)>;
        if constexpr (std::is_same_v<S, BoxShape>) {
          corners(0.5 * s.size);
        } else if constexpr (std::is_same_v<S, SphereShape>) {
          r = (X_BS.p - c_B).norm() + s.radius;
        } else if constexpr (std::is_same_v<S, CylinderShape>) {
          corners(Eigen::Vector3d(s.radius, s.radius, 0.5 * s.length));
        } else if (s.mesh) {
          for (const Eigen::Vector3d& v : s.mesh->vertices)
            r = std::max(r, (X_BS * v - c_B).norm());
        }
      },
      shape);
  return r;
}

double FarthestFrom(const Shape& shape, const Eigen::Vector3d& c_B) {
  if (const auto* compound = std::get_if<CompoundShape>(&shape)) {
    double r = 0.0;
    for (const CompoundPart& part : compound->parts)
      r = std::max(r, FarthestFrom(part.shape, part.X_BP, c_B));
    return r;
  }
  return std::visit(
      [&](const auto& s) -> double {
        using S = std::decay_t<decltype(s)>;
        if constexpr (std::is_same_v<S, CompoundShape>) {
          return 0.0;
        } else {
          return FarthestFrom(PrimitiveShape(s), Pose(), c_B);
        }
      },
      shape);
}

void CheckFriction(Checker& c, double friction, const std::string& pointer) {
  if (!c.Finite(friction, pointer)) return;
  if (friction < 0.0 || friction > kMaxFriction) {
    c.Add(pointer, "friction " + Num(friction) + " is outside [0, 10]");
  }
}

// Validates one body and computes its mass properties. Returns false if they are unusable.
// Mass comes from the density (1000 kg/m^3, recorded in the body, when neither density nor mass
// is given) or from the explicit mass; explicit mass without inertia scales the shape's volume
// inertia; an explicit centre of mass replaces the centroid.
bool CheckBody(Checker& c, Body& body, const std::string& ptr) {
  const SceneLimits& limits = c.limits();
  if (body.id < kMinBodyId || body.id > kMaxBodyId) {
    c.Add(ptr + "/id", "id " + std::to_string(body.id) + " is outside [0, 1000000000]");
  }
  if (body.name.size() > kMaxNameBytes) c.Add(ptr + "/name", "longer than 256 bytes");
  c.CheckPose(&body.X_WB, ptr + "/pose");
  CheckFriction(c, body.friction, ptr + "/friction");

  bool mass_ok = true;
  if (body.density && body.mass) {
    c.Add(ptr + "/mass", "density and mass are mutually exclusive");
    mass_ok = false;
  }
  if (body.inertia && !body.mass) {
    c.Add(ptr + "/inertia", "inertia requires an explicit mass");
    mass_ok = false;
  }
  if (body.density) {
    if (!c.Finite(*body.density, ptr + "/density")) {
      mass_ok = false;
    } else if (!(*body.density > 0.0)) {
      c.Add(ptr + "/density", "must be positive, got " + Num(*body.density));
      mass_ok = false;
    }
  }
  if (body.mass) {
    if (!c.Finite(*body.mass, ptr + "/mass")) {
      mass_ok = false;
    } else if (!(*body.mass >= limits.min_mass && *body.mass <= limits.max_mass)) {
      c.Add(ptr + "/mass", "mass " + Num(*body.mass) + " kg is outside [" + Num(limits.min_mass) +
                               ", " + Num(limits.max_mass) + "] kg");
      mass_ok = false;
    }
  }
  if (body.inertia && !c.CheckInertia(*body.inertia, ptr + "/inertia")) mass_ok = false;
  if (body.p_BoBcm && !c.Coordinates(*body.p_BoBcm, ptr + "/center_of_mass")) mass_ok = false;

  const bool explicit_inertia = body.mass.has_value() && body.inertia.has_value();
  const size_t before = c.violations().size();
  std::optional<MassProperties> volume = c.CheckShape(body.shape, ptr + "/shape", explicit_inertia);
  const bool shape_ok = c.violations().size() == before;
  if (!mass_ok || !shape_ok) return false;

  if (!body.density && !body.mass) body.density = kDefaultDensity;
  MassProperties mp;
  if (body.density) {
    mp = ScaleByDensity(*volume, *body.density);
    if (!(mp.mass >= limits.min_mass && mp.mass <= limits.max_mass)) {
      c.Add(ptr + "/density", "resulting mass " + Num(mp.mass) + " kg is outside [" +
                                  Num(limits.min_mass) + ", " + Num(limits.max_mass) + "] kg");
      return false;
    }
  } else if (body.inertia) {
    mp.mass = *body.mass;
    mp.I_Bcm = *body.inertia;
    // Without a closed shape there is no centroid to fall back on: the body origin is used.
    if (volume) mp.p_BoBcm = volume->p_BoBcm;
    // No mass inside the shape has a moment above m r^2, r the farthest the shape reaches from
    // the centre of mass: 1e308 on a 1 kg box of 0.1 m is a typo, and it made a garbage verdict.
    const Eigen::Vector3d com = body.p_BoBcm ? *body.p_BoBcm : mp.p_BoBcm;
    const double r = FarthestFrom(body.shape, com);
    const double bound = mp.mass * r * r * (1.0 + kInertiaSlop);
    const double largest = mp.I_Bcm.diagonal().maxCoeff();
    if (r > 0.0 && largest > bound) {
      c.Add(ptr + "/inertia", "a principal moment of " + Num(largest) + " kg m^2 is more than a " +
                                  Num(mp.mass) +
                                  " kg body of this shape can have (at most m r^2 = " + Num(bound) +
                                  " kg m^2, r = " + Num(r) + " m from its centre of mass)");
      return false;
    }
  } else {
    // Explicit mass only: the shape's inertia, scaled to that mass (uniform density).
    mp = ScaleByDensity(*volume, *body.mass / volume->mass);
  }
  // An explicit centre of mass moves the COM; the inertia stays the one about the COM.
  if (body.p_BoBcm) mp.p_BoBcm = *body.p_BoBcm;
  if (!mp.I_Bcm.allFinite() || !std::isfinite(mp.mass)) {
    c.Add(ptr + "/shape", "mass properties are not finite");
    return false;
  }
  body.mass_properties = mp;
  return true;
}

}  // namespace

Result<Scene> ValidateScene(Scene scene, const SceneLimits& limits) {
  Checker c(limits);
  if (scene.name.size() > kMaxNameBytes) c.Add("/name", "longer than 256 bytes");
  for (int k = 0; k < 3; ++k)
    c.Finite(scene.gravity[k], Idx("/gravity", k));
  if (scene.gravity.allFinite() && scene.gravity.norm() > kMaxGravity) {
    c.Add("/gravity", "|g| = " + Num(scene.gravity.norm()) + " exceeds 1000 m/s^2");
  }
  if (c.Finite(scene.ground.height, "/ground/height") &&
      std::abs(scene.ground.height) > limits.max_coordinate) {
    c.Add("/ground/height", "exceeds the coordinate limit " + Num(limits.max_coordinate));
  }
  CheckFriction(c, scene.ground.friction, "/ground/friction");

  const int max_bodies = std::min(limits.max_bodies, kMaxBodies);
  if (scene.bodies.empty()) {
    c.Add("/bodies", "a scene needs at least one body");
  } else if (scene.bodies.size() > static_cast<size_t>(max_bodies)) {
    // Over the limit nothing else about the bodies is worth computing.
    c.Add("/bodies", std::to_string(scene.bodies.size()) + " bodies exceed the limit of " +
                         std::to_string(max_bodies));
    return Fail(ErrorCode::kInvalidArgument, "invalid scene", std::move(c.violations()));
  }

  std::unordered_map<int, size_t> index_of_id;
  std::vector<bool> usable(scene.bodies.size(), false);
  for (size_t i = 0; i < scene.bodies.size(); ++i) {
    Body& body = scene.bodies[i];
    const std::string ptr = Idx("/bodies", i);
    auto [it, inserted] = index_of_id.try_emplace(body.id, i);
    if (!inserted) {
      c.Add(ptr + "/id", "duplicate id " + std::to_string(body.id) + " (also /bodies/" +
                             std::to_string(it->second) + ")");
    }
    usable[i] = CheckBody(c, body, ptr);
  }
  if (c.scene_triangles() > limits.max_triangles_per_scene) {
    c.Add("/bodies", std::to_string(c.scene_triangles()) + " mesh triangles exceed the limit " +
                         std::to_string(limits.max_triangles_per_scene) + " per scene");
  }

  // The heaviest / lightest ratio among moving bodies bounds the conditioning of the dynamics.
  int lightest = -1, heaviest = -1;
  for (size_t i = 0; i < scene.bodies.size(); ++i) {
    if (!usable[i] || scene.bodies[i].fixed) continue;
    const double m = scene.bodies[i].mass_properties.mass;
    if (lightest < 0 || m < scene.bodies[lightest].mass_properties.mass) lightest = int(i);
    if (heaviest < 0 || m > scene.bodies[heaviest].mass_properties.mass) heaviest = int(i);
  }
  if (lightest >= 0) {
    const double ratio =
        scene.bodies[heaviest].mass_properties.mass / scene.bodies[lightest].mass_properties.mass;
    if (ratio > limits.max_mass_ratio) {
      c.Add(Idx("/bodies", lightest), "mass ratio " + Num(ratio) + " to /bodies/" +
                                          std::to_string(heaviest) + " exceeds the limit " +
                                          Num(limits.max_mass_ratio));
    }
  }

  if (scene.demonstrations.size() > static_cast<size_t>(limits.max_demonstrations)) {
    c.Add("/demonstrations", std::to_string(scene.demonstrations.size()) +
                                 " demonstrations exceed the limit of " +
                                 std::to_string(limits.max_demonstrations));
  } else {
    for (size_t d = 0; d < scene.demonstrations.size(); ++d) {
      const std::vector<int>& demo = scene.demonstrations[d];
      const std::string dptr = Idx("/demonstrations", d);
      if (demo.empty()) c.Add(dptr, "a demonstration needs at least one body");
      std::unordered_set<int> seen;
      for (size_t k = 0; k < demo.size(); ++k) {
        const std::string p = Idx(dptr, k);
        auto it = index_of_id.find(demo[k]);
        if (it == index_of_id.end()) {
          c.Add(p, "no body has id " + std::to_string(demo[k]));
        } else if (!seen.insert(demo[k]).second) {
          c.Add(p, "body " + std::to_string(demo[k]) + " appears twice");
        } else if (scene.bodies[it->second].fixed) {
          c.Add(p, "body " + std::to_string(demo[k]) + " is fixed and cannot be assembled");
        }
      }
    }
  }

  if (!c.violations().empty()) {
    std::string message =
        "invalid scene: " + c.violations().front().pointer + ": " + c.violations().front().detail;
    if (c.violations().size() > 1) {
      message += " (and " + std::to_string(c.violations().size() - 1) + " more)";
    }
    return Fail(ErrorCode::kInvalidArgument, std::move(message), std::move(c.violations()));
  }
  return scene;
}

}  // namespace dismantle
