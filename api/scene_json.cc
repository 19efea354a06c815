#include "api/scene_json.h"

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <set>
#include <unordered_set>
#include <utility>

#include <nlohmann/json.hpp>

#include "api/json_parse.h"

namespace dismantle {
namespace {

using json = nlohmann::json;
using ojson = nlohmann::ordered_json;

constexpr size_t kMaxNameBytes = 256;
constexpr size_t kMaxParts = 64;
constexpr int64_t kMaxBodyId = 1000000000;
// Per-array cap on listed element errors, so that a broken 100k-vertex mesh gives a short answer.
constexpr int kMaxListed = 20;

std::string Idx(const std::string& base, size_t i) {
  return base + "/" + std::to_string(i);
}
std::string Key(const std::string& base, const std::string& key) {
  return base + "/" + EscapePointerToken(key);
}

// Reads typed values out of the DOM, collecting a violation for each mismatch.
class Reader {
 public:
  void Add(std::string pointer, std::string detail) {
    violations_.push_back({std::move(pointer), std::move(detail)});
  }
  std::vector<FieldViolation>& violations() { return violations_; }

  bool Object(const json& j, const std::string& ptr) {
    if (j.is_object()) return true;
    Add(ptr, "expected an object");
    return false;
  }

  void Fields(const json& obj, const std::string& ptr, std::initializer_list<const char*> allowed) {
    for (auto it = obj.begin(); it != obj.end(); ++it) {
      bool known = false;
      for (const char* name : allowed)
        known = known || it.key() == name;
      if (!known) Add(Key(ptr, it.key()), "unknown field");
    }
  }

  const json* Member(const json& obj, const char* name) {
    auto it = obj.find(name);
    return it == obj.end() ? nullptr : &*it;
  }

  const json* Required(const json& obj, const std::string& ptr, const char* name) {
    const json* m = Member(obj, name);
    if (!m) Add(Key(ptr, name), "required");
    return m;
  }

  std::optional<double> Number(const json& j, const std::string& ptr) {
    if (!j.is_number()) {
      Add(ptr, "expected a number");
      return std::nullopt;
    }
    const double x = j.get<double>();
    if (!std::isfinite(x)) {
      Add(ptr, "expected a finite number");
      return std::nullopt;
    }
    return x;
  }

  std::optional<int64_t> Integer(const json& j, const std::string& ptr, int64_t lo, int64_t hi,
                                 const char* what) {
    bool ok = j.is_number_integer();
    int64_t value = 0;
    if (ok && j.is_number_unsigned()) {
      const uint64_t u = j.get<uint64_t>();
      ok = u <= static_cast<uint64_t>(hi);
      value = static_cast<int64_t>(u);
    } else if (ok) {
      value = j.get<int64_t>();
    }
    if (!ok || value < lo || value > hi) {
      Add(ptr, std::string("expected ") + what);
      return std::nullopt;
    }
    return value;
  }

  std::optional<std::string> String(const json& j, const std::string& ptr, size_t max_bytes) {
    if (!j.is_string()) {
      Add(ptr, "expected a string");
      return std::nullopt;
    }
    const std::string& s = j.get_ref<const std::string&>();
    if (s.size() > max_bytes) {
      Add(ptr, "longer than " + std::to_string(max_bytes) + " bytes");
      return std::nullopt;
    }
    return s;
  }

  std::optional<bool> Bool(const json& j, const std::string& ptr) {
    if (!j.is_boolean()) {
      Add(ptr, "expected true or false");
      return std::nullopt;
    }
    return j.get<bool>();
  }

  // An array of exactly n numbers.
  std::optional<std::vector<double>> Numbers(const json& j, const std::string& ptr, size_t n) {
    if (!j.is_array() || j.size() != n) {
      Add(ptr, "expected " + std::to_string(n) + " numbers");
      return std::nullopt;
    }
    std::vector<double> out(n);
    bool ok = true;
    for (size_t k = 0; k < n; ++k) {
      std::optional<double> x = Number(j[k], Idx(ptr, k));
      if (x) {
        out[k] = *x;
      } else {
        ok = false;
      }
    }
    if (!ok) return std::nullopt;
    return out;
  }

  std::optional<Eigen::Vector3d> Vec3(const json& j, const std::string& ptr) {
    std::optional<std::vector<double>> v = Numbers(j, ptr, 3);
    if (!v) return std::nullopt;
    return Eigen::Vector3d((*v)[0], (*v)[1], (*v)[2]);
  }

 private:
  std::vector<FieldViolation> violations_;
};

class SceneReader {
 public:
  SceneReader(Reader& r, const MeshResolver& resolver) : r_(r), resolver_(resolver) {}

  Pose ReadPose(const json& j, const std::string& ptr) {
    Pose pose;
    if (!r_.Object(j, ptr)) return pose;
    r_.Fields(j, ptr, {"position", "orientation", "rpy"});
    if (const json* p = r_.Member(j, "position")) {
      if (auto v = r_.Vec3(*p, ptr + "/position")) pose.p = *v;
    }
    const json* q = r_.Member(j, "orientation");
    const json* rpy = r_.Member(j, "rpy");
    if (q && rpy) {
      r_.Add(ptr + "/rpy", "orientation and rpy are mutually exclusive");
      return pose;
    }
    if (q) {
      // Kept as written: ValidateScene rejects a non-unit quaternion instead of fixing it.
      if (auto v = r_.Numbers(*q, ptr + "/orientation", 4)) {
        pose.q = Eigen::Quaterniond((*v)[0], (*v)[1], (*v)[2], (*v)[3]);
      }
    }
    if (rpy) {
      if (auto v = r_.Vec3(*rpy, ptr + "/rpy"))
        pose.q = QuaternionFromRpy((*v)[0], (*v)[1], (*v)[2]);
    }
    return pose;
  }

  std::shared_ptr<const TriangleMesh> ReadInlineMesh(const json& vertices, const json& triangles,
                                                     const std::string& ptr, double scale) {
    auto mesh = std::make_shared<TriangleMesh>();
    bool ok = true;
    if (!vertices.is_array()) {
      r_.Add(ptr + "/vertices", "expected an array of [x, y, z]");
      ok = false;
    } else {
      int listed = 0;
      mesh->vertices.reserve(vertices.size());
      for (size_t i = 0; i < vertices.size() && listed < kMaxListed; ++i) {
        const size_t before = r_.violations().size();
        if (auto v = r_.Vec3(vertices[i], Idx(ptr + "/vertices", i))) {
          mesh->vertices.push_back(*v * scale);
        }
        listed += static_cast<int>(r_.violations().size() - before);
      }
      ok = listed == 0;
    }
    if (!triangles.is_array()) {
      r_.Add(ptr + "/triangles", "expected an array of [i, j, k]");
      ok = false;
    } else {
      int listed = 0;
      mesh->triangles.reserve(triangles.size());
      for (size_t t = 0; t < triangles.size() && listed < kMaxListed; ++t) {
        const json& tri = triangles[t];
        const std::string tptr = Idx(ptr + "/triangles", t);
        if (!tri.is_array() || tri.size() != 3) {
          r_.Add(tptr, "expected 3 integers");
          ++listed;
          continue;
        }
        std::array<int, 3> idx{};
        for (int k = 0; k < 3; ++k) {
          auto v = r_.Integer(tri[k], Idx(tptr, k), INT32_MIN, INT32_MAX, "an integer index");
          if (v) {
            idx[k] = static_cast<int>(*v);
          } else {
            ++listed;
          }
        }
        mesh->triangles.push_back(idx);
      }
      ok = ok && listed == 0;
    }
    if (!ok) return nullptr;
    return mesh;
  }

  std::shared_ptr<const TriangleMesh> Resolve(MeshRef ref, double scale) {
    if (!resolver_) {
      r_.Add(ref.pointer, "mesh references cannot be resolved here");
      return nullptr;
    }
    Result<std::shared_ptr<const TriangleMesh>> found = resolver_(ref);
    if (!found) {
      if (found.error().violations.empty()) {
        r_.Add(ref.pointer, found.error().message);
      } else {
        for (const FieldViolation& v : found.error().violations)
          r_.Add(v.pointer, v.detail);
      }
      return nullptr;
    }
    if (!*found) {
      r_.Add(ref.pointer, "mesh not found");
      return nullptr;
    }
    if (scale == 1.0) return *found;
    auto scaled = std::make_shared<TriangleMesh>(**found);
    for (Eigen::Vector3d& v : scaled->vertices)
      v *= scale;
    return scaled;
  }

  std::optional<MeshShape> ReadMesh(const json& j, const std::string& ptr) {
    r_.Fields(j, ptr, {"type", "mesh", "file", "vertices", "triangles", "scale"});
    MeshShape shape;
    double apply = 1.0;
    if (const json* s = r_.Member(j, "scale")) {
      std::optional<double> x = r_.Number(*s, ptr + "/scale");
      if (!x) return std::nullopt;
      shape.scale = *x;
      // A bad scale is reported by ValidateScene; the mesh is then kept unscaled.
      if (*x > 0.0) apply = *x;
    }
    const json* id = r_.Member(j, "mesh");
    const json* file = r_.Member(j, "file");
    const json* vertices = r_.Member(j, "vertices");
    const json* triangles = r_.Member(j, "triangles");
    const int sources = (id ? 1 : 0) + (file ? 1 : 0) + (vertices || triangles ? 1 : 0);
    if (sources != 1) {
      r_.Add(ptr, sources == 0 ? "a mesh needs one of mesh, file or vertices + triangles"
                               : "mesh, file and vertices + triangles are mutually exclusive");
      return std::nullopt;
    }
    if (id) {
      std::optional<std::string> value = r_.String(*id, ptr + "/mesh", 1024);
      if (!value) return std::nullopt;
      shape.mesh_id = *value;
      shape.mesh = Resolve(MeshRef{MeshRef::Kind::kId, *value, ptr + "/mesh"}, apply);
    } else if (file) {
      std::optional<std::string> value = r_.String(*file, ptr + "/file", 4096);
      if (!value) return std::nullopt;
      shape.file = *value;
      shape.mesh = Resolve(MeshRef{MeshRef::Kind::kFile, *value, ptr + "/file"}, apply);
    } else {
      if (!vertices) r_.Add(ptr + "/vertices", "required");
      if (!triangles) r_.Add(ptr + "/triangles", "required");
      if (!vertices || !triangles) return std::nullopt;
      shape.mesh = ReadInlineMesh(*vertices, *triangles, ptr, apply);
      if (!shape.mesh) return std::nullopt;
      shape.scale = 1.0;  // applied to the stored vertices
    }
    if (!shape.mesh) return std::nullopt;
    return shape;
  }

  std::optional<Shape> ReadShape(const json& j, const std::string& ptr, bool allow_compound) {
    if (!r_.Object(j, ptr)) return std::nullopt;
    const json* type_j = r_.Required(j, ptr, "type");
    if (!type_j) return std::nullopt;
    std::optional<std::string> type = r_.String(*type_j, ptr + "/type", 64);
    if (!type) return std::nullopt;
    if (*type == "box") {
      r_.Fields(j, ptr, {"type", "size"});
      const json* size = r_.Required(j, ptr, "size");
      if (!size) return std::nullopt;
      auto v = r_.Vec3(*size, ptr + "/size");
      if (!v) return std::nullopt;
      return BoxShape{*v};
    }
    if (*type == "sphere") {
      r_.Fields(j, ptr, {"type", "radius"});
      const json* radius = r_.Required(j, ptr, "radius");
      if (!radius) return std::nullopt;
      auto x = r_.Number(*radius, ptr + "/radius");
      if (!x) return std::nullopt;
      return SphereShape{*x};
    }
    if (*type == "cylinder") {
      r_.Fields(j, ptr, {"type", "radius", "length"});
      const json* radius = r_.Required(j, ptr, "radius");
      const json* length = r_.Required(j, ptr, "length");
      std::optional<double> rv, lv;
      if (radius) rv = r_.Number(*radius, ptr + "/radius");
      if (length) lv = r_.Number(*length, ptr + "/length");
      if (!rv || !lv) return std::nullopt;
      return CylinderShape{*rv, *lv};
    }
    if (*type == "mesh") {
      std::optional<MeshShape> mesh = ReadMesh(j, ptr);
      if (!mesh) return std::nullopt;
      return *mesh;
    }
    if (*type == "compound") {
      if (!allow_compound) {
        r_.Add(ptr + "/type", "a compound part cannot itself be a compound");
        return std::nullopt;
      }
      r_.Fields(j, ptr, {"type", "parts"});
      const json* parts = r_.Required(j, ptr, "parts");
      if (!parts) return std::nullopt;
      if (!parts->is_array() || parts->empty() || parts->size() > kMaxParts) {
        r_.Add(ptr + "/parts", "expected an array of 1 to 64 parts");
        return std::nullopt;
      }
      CompoundShape compound;
      bool ok = true;
      for (size_t k = 0; k < parts->size(); ++k) {
        const json& part = (*parts)[k];
        const std::string pptr = Idx(ptr + "/parts", k);
        if (!r_.Object(part, pptr)) {
          ok = false;
          continue;
        }
        r_.Fields(part, pptr, {"shape", "pose"});
        CompoundPart out;
        if (const json* pose = r_.Member(part, "pose")) out.X_BP = ReadPose(*pose, pptr + "/pose");
        const json* shape = r_.Required(part, pptr, "shape");
        std::optional<Shape> s;
        if (shape) s = ReadShape(*shape, pptr + "/shape", false);
        if (!s) {
          ok = false;
          continue;
        }
        std::visit(
            [&out](auto&& v) {
              using T = std::decay_t<decltype(v)>;
              if constexpr (!std::is_same_v<T, CompoundShape>) out.shape = v;
            },
            *s);
        compound.parts.push_back(std::move(out));
      }
      if (!ok) return std::nullopt;
      return compound;
    }
    r_.Add(ptr + "/type", "unknown shape type \"" + *type +
                              "\" (expected box, sphere, cylinder, mesh or compound)");
    return std::nullopt;
  }

  Body ReadBody(const json& j, const std::string& ptr, size_t index) {
    Body body;
    // A placeholder id that collides with nothing; the violation below names the real problem.
    body.id = -1 - static_cast<int>(index);
    if (!r_.Object(j, ptr)) return body;
    r_.Fields(j, ptr,
              {"id", "name", "shape", "pose", "density", "mass", "inertia", "center_of_mass",
               "friction", "fixed", "mass_properties"});
    if (const json* id = r_.Required(j, ptr, "id")) {
      if (auto v = r_.Integer(*id, ptr + "/id", 0, kMaxBodyId, "an integer in [0, 1000000000]")) {
        body.id = static_cast<int>(*v);
      }
    }
    if (const json* name = r_.Member(j, "name")) {
      if (auto v = r_.String(*name, ptr + "/name", kMaxNameBytes)) body.name = *v;
    }
    if (const json* shape = r_.Required(j, ptr, "shape")) {
      if (auto s = ReadShape(*shape, ptr + "/shape", true)) body.shape = std::move(*s);
    }
    if (const json* pose = r_.Member(j, "pose")) body.X_WB = ReadPose(*pose, ptr + "/pose");
    const json* density = r_.Member(j, "density");
    const json* mass = r_.Member(j, "mass");
    if (density && mass) r_.Add(ptr + "/mass", "density and mass are mutually exclusive");
    if (density) body.density = r_.Number(*density, ptr + "/density");
    if (mass) body.mass = r_.Number(*mass, ptr + "/mass");
    if (const json* inertia = r_.Member(j, "inertia")) {
      if (!mass) r_.Add(ptr + "/inertia", "inertia requires an explicit mass");
      if (auto v = r_.Numbers(*inertia, ptr + "/inertia", 6)) {
        const std::vector<double>& e = *v;
        Eigen::Matrix3d I;
        I << e[0], e[3], e[4], e[3], e[1], e[5], e[4], e[5], e[2];
        body.inertia = I;
      }
    }
    if (const json* com = r_.Member(j, "center_of_mass")) {
      body.p_BoBcm = r_.Vec3(*com, ptr + "/center_of_mass");
    }
    if (const json* friction = r_.Member(j, "friction")) {
      if (auto v = r_.Number(*friction, ptr + "/friction")) body.friction = *v;
    }
    if (const json* fixed = r_.Member(j, "fixed")) {
      if (auto v = r_.Bool(*fixed, ptr + "/fixed")) body.fixed = *v;
    }
    if (const json* mp = r_.Member(j, "mass_properties")) {
      // Output of SceneToJson, accepted so that a stored scene parses again; recomputed.
      r_.Object(*mp, ptr + "/mass_properties");
    }
    return body;
  }

  std::optional<std::vector<int>> ReadDemonstration(const json& j, const std::string& ptr) {
    if (!j.is_array()) {
      r_.Add(ptr, "expected an array of body ids");
      return std::nullopt;
    }
    std::vector<int> ids;
    bool ok = true;
    for (size_t k = 0; k < j.size(); ++k) {
      auto v = r_.Integer(j[k], Idx(ptr, k), INT32_MIN, INT32_MAX, "a body id (integer)");
      if (v) {
        ids.push_back(static_cast<int>(*v));
      } else {
        ok = false;
      }
    }
    if (!ok) return std::nullopt;
    return ids;
  }

  Scene ReadScene(const json& root, const SceneLimits& limits) {
    Scene scene;
    if (!r_.Object(root, "")) return scene;
    r_.Fields(root, "", {"version", "name", "gravity", "ground", "bodies", "demonstrations"});
    if (const json* version = r_.Member(root, "version")) {
      if (!version->is_number_integer() || version->get<int64_t>() != 1) {
        r_.Add("/version", "expected 1");
      }
    }
    if (const json* name = r_.Member(root, "name")) {
      if (auto v = r_.String(*name, "/name", kMaxNameBytes)) scene.name = *v;
    }
    if (const json* g = r_.Member(root, "gravity")) {
      if (auto v = r_.Vec3(*g, "/gravity")) scene.gravity = *v;
    }
    if (const json* ground = r_.Member(root, "ground")) {
      if (ground->is_boolean()) {
        scene.ground.enabled = ground->get<bool>();
      } else if (ground->is_object()) {
        r_.Fields(*ground, "/ground", {"height", "friction"});
        if (const json* h = r_.Member(*ground, "height")) {
          if (auto v = r_.Number(*h, "/ground/height")) scene.ground.height = *v;
        }
        if (const json* f = r_.Member(*ground, "friction")) {
          if (auto v = r_.Number(*f, "/ground/friction")) scene.ground.friction = *v;
        }
      } else {
        r_.Add("/ground", "expected true, false or {\"height\", \"friction\"}");
      }
    }
    if (const json* bodies = r_.Required(root, "", "bodies")) {
      const size_t max_bodies = static_cast<size_t>(std::min(limits.max_bodies, kMaxBodies));
      if (!bodies->is_array()) {
        r_.Add("/bodies", "expected an array of bodies");
      } else if (bodies->size() > max_bodies) {
        // Not parsed further: the mesh references of a too-large scene are not worth resolving.
        r_.Add("/bodies", std::to_string(bodies->size()) + " bodies exceed the limit of " +
                              std::to_string(max_bodies));
      } else {
        for (size_t i = 0; i < bodies->size(); ++i) {
          scene.bodies.push_back(ReadBody((*bodies)[i], Idx("/bodies", i), i));
        }
      }
    }
    if (const json* demos = r_.Member(root, "demonstrations")) {
      if (!demos->is_array()) {
        r_.Add("/demonstrations", "expected an array of arrays of body ids");
      } else if (demos->size() > static_cast<size_t>(limits.max_demonstrations)) {
        r_.Add("/demonstrations", std::to_string(demos->size()) +
                                      " demonstrations exceed the limit of " +
                                      std::to_string(limits.max_demonstrations));
      } else {
        for (size_t d = 0; d < demos->size(); ++d) {
          auto ids = ReadDemonstration((*demos)[d], Idx("/demonstrations", d));
          scene.demonstrations.push_back(ids ? *ids : std::vector<int>{});
        }
      }
    }
    return scene;
  }

 private:
  Reader& r_;
  const MeshResolver& resolver_;
};

// True if pointer `a` equals `b` or is an ancestor of it (component-wise).
bool IsPrefix(const std::string& a, const std::string& b) {
  return b.compare(0, a.size(), a) == 0 && (b.size() == a.size() || b[a.size()] == '/');
}

int Depth(const std::string& pointer) {
  int n = 0;
  for (char c : pointer)
    n += c == '/' ? 1 : 0;
  return n;
}

tl::unexpected<Error> FailViolations(const char* what, std::vector<FieldViolation> violations) {
  std::string message = std::string(what) + ": " +
                        (violations.front().pointer.empty() ? "/" : violations.front().pointer) +
                        ": " + violations.front().detail;
  if (violations.size() > 1) {
    message += " (and " + std::to_string(violations.size() - 1) + " more)";
  }
  return Fail(ErrorCode::kInvalidArgument, std::move(message), std::move(violations));
}

ojson Vec(const Eigen::Vector3d& v) {
  return ojson::array({v.x(), v.y(), v.z()});
}

ojson PoseToJson(const Pose& X) {
  ojson out;
  out["position"] = Vec(X.p);
  out["orientation"] = ojson::array({X.q.w(), X.q.x(), X.q.y(), X.q.z()});
  return out;
}

ojson InertiaToJson(const Eigen::Matrix3d& I) {
  return ojson::array({I(0, 0), I(1, 1), I(2, 2), I(0, 1), I(0, 2), I(1, 2)});
}

ojson ShapeToJson(const Shape& shape);

ojson PrimitiveToJson(const PrimitiveShape& shape) {
  return std::visit(
      [](const auto& s) {
        return ShapeToJson(Shape(s));
      },
      shape);
}

ojson ShapeToJson(const Shape& shape) {
  ojson out;
  if (const auto* box = std::get_if<BoxShape>(&shape)) {
    out["type"] = "box";
    out["size"] = Vec(box->size);
  } else if (const auto* sphere = std::get_if<SphereShape>(&shape)) {
    out["type"] = "sphere";
    out["radius"] = sphere->radius;
  } else if (const auto* cyl = std::get_if<CylinderShape>(&shape)) {
    out["type"] = "cylinder";
    out["radius"] = cyl->radius;
    out["length"] = cyl->length;
  } else if (const auto* mesh = std::get_if<MeshShape>(&shape)) {
    out["type"] = "mesh";
    if (!mesh->mesh_id.empty()) {
      out["mesh"] = mesh->mesh_id;
      out["scale"] = mesh->scale;
    } else if (!mesh->file.empty()) {
      out["file"] = mesh->file;
      out["scale"] = mesh->scale;
    } else {
      // Inline vertices are stored scaled, so the written scale is 1.
      ojson vertices = ojson::array();
      ojson triangles = ojson::array();
      if (mesh->mesh) {
        for (const auto& v : mesh->mesh->vertices)
          vertices.push_back(Vec(v));
        for (const auto& t : mesh->mesh->triangles) {
          triangles.push_back(ojson::array({t[0], t[1], t[2]}));
        }
      }
      out["vertices"] = std::move(vertices);
      out["triangles"] = std::move(triangles);
      out["scale"] = 1.0;
    }
  } else {
    const auto& compound = std::get<CompoundShape>(shape);
    out["type"] = "compound";
    ojson parts = ojson::array();
    for (const CompoundPart& part : compound.parts) {
      ojson p;
      p["shape"] = PrimitiveToJson(part.shape);
      p["pose"] = PoseToJson(part.X_BP);
      parts.push_back(std::move(p));
    }
    out["parts"] = std::move(parts);
  }
  return out;
}

}  // namespace

Result<Scene> ParseScene(std::string_view json_text, const MeshResolver& resolver,
                         const SceneLimits& limits, bool stored) {
  Result<json> root = ParseJson(json_text, "", stored);
  if (!root) return FailViolations("invalid scene JSON", std::move(root.error().violations));
  Reader reader;
  SceneReader scene_reader(reader, resolver);
  Scene scene = scene_reader.ReadScene(*root, limits);
  std::vector<FieldViolation> violations = std::move(reader.violations());

  Result<Scene> validated = ValidateScene(std::move(scene), limits);
  if (!validated) {
    // A field that already failed to parse holds a placeholder, so semantic findings on it (or
    // on its parents below the top level) would only repeat or mislead.
    const size_t parse_count = violations.size();
    for (FieldViolation& v : validated.error().violations) {
      bool related = false;
      for (size_t k = 0; k < parse_count && !related; ++k) {
        const std::string& p = violations[k].pointer;
        related = IsPrefix(p, v.pointer) || (Depth(v.pointer) > 1 && IsPrefix(v.pointer, p));
      }
      if (!related) violations.push_back(std::move(v));
    }
  }
  if (!violations.empty()) return FailViolations("invalid scene", std::move(violations));
  return validated;
}

std::string SceneToJson(const Scene& scene, int indent) {
  ojson out;
  out["version"] = 1;
  out["name"] = scene.name;
  out["gravity"] = Vec(scene.gravity);
  if (scene.ground.enabled) {
    out["ground"] = {{"height", scene.ground.height}, {"friction", scene.ground.friction}};
  } else {
    out["ground"] = false;
  }
  ojson bodies = ojson::array();
  for (const Body& body : scene.bodies) {
    ojson b;
    b["id"] = body.id;
    b["name"] = body.name;
    b["shape"] = ShapeToJson(body.shape);
    b["pose"] = PoseToJson(body.X_WB);
    if (body.mass) {
      b["mass"] = *body.mass;
      if (body.inertia) b["inertia"] = InertiaToJson(*body.inertia);
    } else {
      b["density"] = body.density.value_or(1000.0);
    }
    if (body.p_BoBcm) b["center_of_mass"] = Vec(*body.p_BoBcm);
    b["friction"] = body.friction;
    b["fixed"] = body.fixed;
    const MassProperties& mp = body.mass_properties;
    b["mass_properties"] = {{"mass", mp.mass},
                            {"center_of_mass", Vec(mp.p_BoBcm)},
                            {"inertia", InertiaToJson(mp.I_Bcm)}};
    bodies.push_back(std::move(b));
  }
  out["bodies"] = std::move(bodies);
  out["demonstrations"] = scene.demonstrations;
  return out.dump(indent, ' ', false, ojson::error_handler_t::replace);
}

Result<std::vector<std::vector<int>>> ParseDemonstrations(std::string_view json_text) {
  Result<json> root = ParseJson(json_text);
  if (!root) {
    return FailViolations("invalid demonstrations JSON", std::move(root.error().violations));
  }
  Reader reader;
  MeshResolver none;
  SceneReader scene_reader(reader, none);
  std::vector<std::vector<int>> demos;
  if (!root->is_array()) {
    reader.Add("", "expected an array of arrays of body ids");
  } else {
    for (size_t d = 0; d < root->size(); ++d) {
      const std::string ptr = Idx("", d);
      auto ids = scene_reader.ReadDemonstration((*root)[d], ptr);
      if (!ids) continue;
      if (ids->empty()) reader.Add(ptr, "a demonstration needs at least one body");
      std::unordered_set<int> seen;
      for (size_t k = 0; k < ids->size(); ++k) {
        if (!seen.insert((*ids)[k]).second) {
          reader.Add(Idx(ptr, k), "body " + std::to_string((*ids)[k]) + " appears twice");
        }
      }
      demos.push_back(std::move(*ids));
    }
  }
  if (!reader.violations().empty()) {
    return FailViolations("invalid demonstrations", std::move(reader.violations()));
  }
  return demos;
}

}  // namespace dismantle
