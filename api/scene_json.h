#pragma once
// The scene JSON format, version 1 (SPEC.md section 2): a strict parser that reports every bad
// field by JSON pointer, and a writer of the normalised form. nlohmann-json stays in the .cc.

#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/error.h"
#include "core/scene/mesh.h"
#include "core/scene/scene.h"
#include "core/scene/validate.h"

namespace dismantle {

/// A reference from a mesh shape to a mesh stored elsewhere.
struct MeshRef {
  enum class Kind { kId, kFile };
  Kind kind = Kind::kId;
  std::string value;    ///< the mesh id or the file path, as written in the scene
  std::string pointer;  ///< JSON pointer of the reference ("/bodies/2/shape/mesh")
};

/// Looks up a referenced mesh and returns it unscaled. Errors should name `ref.pointer`; an error
/// without violations is reported at `ref.pointer` with its message.
using MeshResolver = std::function<Result<std::shared_ptr<const TriangleMesh>>(const MeshRef&)>;

/// Parses a scene JSON text, resolves its mesh references and validates it (ValidateScene).
/// Every violation found is reported, the JSON type errors and the semantic ones merged.
/// `resolver` may be empty if the scene has no mesh references. Inline meshes get their `scale`
/// applied to the vertices and recorded as 1; referenced meshes keep their reference and scale.
/// Compound parts are combined without subtracting overlaps (an overlap counts twice).
/// A scene read back from the store (`stored`) may have strings with a NUL, which uploads now
/// refuse (the PostgreSQL store cannot hold one) but SQLite stored before.
/// Errors: kInvalidArgument with the violations (a syntax error gives the byte position).
Result<Scene> ParseScene(std::string_view json_text, const MeshResolver& resolver,
                         const SceneLimits& limits = {}, bool stored = false);

/// Writes `scene` in normalised form: every field explicit, orientation as [w, x, y, z] and
/// the computed "mass_properties" per body ({"mass", "center_of_mass", "inertia": [ixx, iyy, izz,
/// ixy, ixz, iyz]}). ParseScene of the output gives an equal scene. `indent` < 0 is compact.
std::string SceneToJson(const Scene& scene, int indent = -1);

/// Parses a demonstrations file: a JSON array of arrays of body ids (integers).
/// Errors: kInvalidArgument naming the pointer ("/1/3").
Result<std::vector<std::vector<int>>> ParseDemonstrations(std::string_view json_text);

}  // namespace dismantle
