#include "tests/support/bad_scenes.h"

namespace dismantle::testing {

namespace {

const std::string kBox = R"("shape": {"type": "box", "size": [0.1, 0.1, 0.1]})";
const std::string kTetraVertices = R"([[0,0,0],[0.1,0,0],[0,0.1,0],[0,0,0.1]])";
const std::string kTetraTriangles = R"([[0,2,1],[0,1,3],[0,3,2],[1,2,3]])";

// A scene whose only body has `fields` (which must include a shape) and id 1.
std::string One(const std::string& fields, const std::string& top = "") {
  return R"({)" + top + R"("bodies": [{"id": 1, )" + fields + "}]}";
}
// A scene with one box body (id 1) plus `fields` for that body.
std::string Box(const std::string& fields) {
  return One(kBox + ", " + fields);
}
// A scene with one box body and the top-level members `top`.
std::string Top(const std::string& top) {
  return One(kBox, top + ", ");
}
// A scene with one inline-mesh body.
std::string Mesh(const std::string& vertices, const std::string& triangles,
                 const std::string& extra = "") {
  return One(R"("shape": {"type": "mesh", "vertices": )" + vertices + R"(, "triangles": )" +
             triangles + "}" + extra);
}
// Three box bodies 1, 2, 3 (3 fixed) and the given demonstrations.
std::string Demos(const std::string& demos) {
  return R"({"bodies": [{"id": 1, )" + kBox + R"(}, {"id": 2, )" + kBox +
         R"(, "pose": {"position": [0, 0, 0.1]}}, {"id": 3, "fixed": true, )" + kBox +
         R"(, "pose": {"position": [0, 0, 0.2]}}], "demonstrations": )" + demos + "}";
}
std::string ManyBodies(int n) {
  std::string bodies;
  for (int i = 0; i < n; ++i) {
    if (i > 0) bodies += ", ";
    bodies += R"({"id": )" + std::to_string(i) + ", " + kBox + "}";
  }
  return R"({"bodies": [)" + bodies + "]}";
}
std::string ManyParts(int n) {
  std::string parts;
  for (int i = 0; i < n; ++i) {
    if (i > 0) parts += ", ";
    parts += R"({"shape": {"type": "sphere", "radius": 0.01}})";
  }
  return One(R"("shape": {"type": "compound", "parts": [)" + parts + "]}");
}
std::string Repeat(const std::string& s, int n) {
  std::string out;
  for (int i = 0; i < n; ++i)
    out += s;
  return out;
}

}  // namespace

std::vector<BadScene> BadSceneTable() {
  return {
      // JSON-level problems.
      {"syntax error", R"({"bodies": [)", ""},
      {"root is not an object", "[1, 2]", ""},
      {"nesting deeper than 64", Repeat("[", 100) + Repeat("]", 100), Repeat("/0", 64)},
      {"duplicate key", One(R"("shape": {"type": "box", "type": "sphere", "radius": 1})"),
       "/bodies/0/shape/type"},
      {"number overflow in a position", Box(R"("pose": {"position": [1e400, 0, 0]})"),
       "/bodies/0/pose/position/0"},
      {"number overflow in the ground height", Top(R"("ground": {"height": -1e400})"),
       "/ground/height"},
      {"number overflow in a centre of mass", Box(R"("mass": 1, "center_of_mass": [0, 1e999, 0])"),
       "/bodies/0/center_of_mass/1"},
      {"unknown top-level field", Top(R"("colour": "red")"), "/colour"},
      {"unknown body field", Box(R"("colour": "red")"), "/bodies/0/colour"},
      {"unknown pose field", Box(R"("pose": {"position": [0, 0, 0], "scale": 2})"),
       "/bodies/0/pose/scale"},
      {"unknown shape field", One(R"("shape": {"type": "sphere", "radius": 1, "size": 2})"),
       "/bodies/0/shape/size"},
      {"version 2", Top(R"("version": 2)"), "/version"},
      {"bodies missing", R"({"name": "x"})", "/bodies"},
      {"bodies empty", R"({"bodies": []})", "/bodies"},
      {"65 bodies", ManyBodies(65), "/bodies"},
      {"id is a string", R"({"bodies": [{"id": "1", )" + kBox + "}]}", "/bodies/0/id"},
      {"id negative", R"({"bodies": [{"id": -1, )" + kBox + "}]}", "/bodies/0/id"},
      {"id too large", R"({"bodies": [{"id": 10000000000, )" + kBox + "}]}", "/bodies/0/id"},
      {"id missing", R"({"bodies": [{)" + kBox + "}]}", "/bodies/0/id"},
      {"duplicate id", R"({"bodies": [{"id": 4, )" + kBox + R"(}, {"id": 4, )" + kBox + "}]}",
       "/bodies/1/id"},
      {"name too long", Box(R"("name": ")" + std::string(300, 'a') + R"(")"), "/bodies/0/name"},
      {"fixed not a boolean", Box(R"("fixed": 1)"), "/bodies/0/fixed"},
      // Shapes.
      {"missing shape", One(R"("name": "no shape")"), "/bodies/0/shape"},
      {"shape not an object", One(R"("shape": "box")"), "/bodies/0/shape"},
      {"unknown shape type", One(R"("shape": {"type": "cone", "radius": 1})"),
       "/bodies/0/shape/type"},
      {"negative size", One(R"("shape": {"type": "box", "size": [0.1, -0.1, 0.1]})"),
       "/bodies/0/shape/size/1"},
      {"size too small", One(R"("shape": {"type": "box", "size": [1e-5, 0.1, 0.1]})"),
       "/bodies/0/shape/size/0"},
      {"size too large", One(R"("shape": {"type": "box", "size": [0.1, 0.1, 5000]})"),
       "/bodies/0/shape/size/2"},
      {"wrong array length", One(R"("shape": {"type": "box", "size": [0.1, 0.1]})"),
       "/bodies/0/shape/size"},
      {"size element not a number", One(R"("shape": {"type": "box", "size": [0.1, null, 1]})"),
       "/bodies/0/shape/size/1"},
      {"zero radius", One(R"("shape": {"type": "sphere", "radius": 0})"), "/bodies/0/shape/radius"},
      {"radius not a number", One(R"("shape": {"type": "sphere", "radius": "big"})"),
       "/bodies/0/shape/radius"},
      {"cylinder length zero", One(R"("shape": {"type": "cylinder", "radius": 1, "length": 0})"),
       "/bodies/0/shape/length"},
      {"cylinder length missing", One(R"("shape": {"type": "cylinder", "radius": 1})"),
       "/bodies/0/shape/length"},
      {"too many parts", ManyParts(65), "/bodies/0/shape/parts"},
      {"no parts", One(R"("shape": {"type": "compound", "parts": []})"), "/bodies/0/shape/parts"},
      {"compound in a compound",
       One(R"("shape": {"type": "compound", "parts": [{"shape": {"type": "compound", "parts": []}}]})"),
       "/bodies/0/shape/parts/0/shape/type"},
      {"bad part size",
       One(R"("shape": {"type": "compound", "parts": [{"shape": {"type": "sphere", "radius": 0.1}},
           {"shape": {"type": "box", "size": [0, 1, 1]}}]})"),
       "/bodies/0/shape/parts/1/shape/size/0"},
      {"non-unit part quaternion",
       One(R"("shape": {"type": "compound", "parts": [{"shape": {"type": "sphere", "radius": 0.1},
           "pose": {"orientation": [0.9, 0, 0, 0]}}]})"),
       "/bodies/0/shape/parts/0/pose/orientation"},
      {"unknown part field",
       One(R"("shape": {"type": "compound", "parts": [{"shape": {"type": "sphere", "radius": 0.1},
           "color": 1}]})"),
       "/bodies/0/shape/parts/0/color"},
      // Meshes.
      {"mesh and vertices both given",
       One(R"("shape": {"type": "mesh", "mesh": "cube", "vertices": [], "triangles": []})"),
       "/bodies/0/shape"},
      {"vertices without triangles", One(R"("shape": {"type": "mesh", "vertices": [[0,0,0]]})"),
       "/bodies/0/shape/triangles"},
      {"mesh id not found", One(R"("shape": {"type": "mesh", "mesh": "missing"})"),
       "/bodies/0/shape/mesh"},
      {"mesh file not found", One(R"("shape": {"type": "mesh", "file": "missing.obj"})"),
       "/bodies/0/shape/file"},
      {"mesh scale zero", One(R"("shape": {"type": "mesh", "mesh": "cube", "scale": 0})"),
       "/bodies/0/shape/scale"},
      {"empty mesh", Mesh("[]", "[]"), "/bodies/0/shape/vertices"},
      {"only 3 vertices", Mesh("[[0,0,0],[1,0,0],[0,1,0]]", "[[0,1,2],[0,2,1],[0,1,2],[0,2,1]]"),
       "/bodies/0/shape/vertices"},
      {"vertex not 3 numbers", Mesh(R"([[0,0,0],[0.1,0,0],[0,0.1],[0,0,0.1]])", kTetraTriangles),
       "/bodies/0/shape/vertices/2"},
      {"vertex coordinate not a number",
       Mesh(R"([[0,0,0],[0.1,0,0],[0,true,0],[0,0,0.1]])", kTetraTriangles),
       "/bodies/0/shape/vertices/2/1"},
      {"vertex beyond the coordinate limit",
       Mesh(R"([[0,0,0],[5000,0,0],[0,0.1,0],[0,0,0.1]])", kTetraTriangles),
       "/bodies/0/shape/vertices/1/0"},
      {"out-of-range triangle index", Mesh(kTetraVertices, "[[0,2,1],[0,1,3],[0,3,2],[1,2,4]]"),
       "/bodies/0/shape/triangles/3/2"},
      {"negative triangle index", Mesh(kTetraVertices, "[[0,2,1],[0,-1,3],[0,3,2],[1,2,3]]"),
       "/bodies/0/shape/triangles/1/1"},
      {"fractional triangle index", Mesh(kTetraVertices, "[[0,2.5,1],[0,1,3],[0,3,2],[1,2,3]]"),
       "/bodies/0/shape/triangles/0/1"},
      {"zero-area triangle",
       Mesh(R"([[0,0,0],[0.1,0,0],[0,0.1,0],[0,0,0.1],[0.05,0,0]])",
            "[[0,2,1],[0,1,3],[0,3,2],[1,2,3],[0,4,1]]"),
       "/bodies/0/shape/triangles/4"},
      {"open inline mesh without explicit mass",
       Mesh(kTetraVertices, "[[0,2,1],[0,1,3],[0,3,2],[0,2,1]]"), "/bodies/0/shape"},
      {"inward mesh", Mesh(kTetraVertices, "[[0,1,2],[0,3,1],[0,2,3],[1,3,2]]"), "/bodies/0/shape"},
      {"open referenced mesh with mass only",
       One(R"("shape": {"type": "mesh", "mesh": "open"}, "mass": 1)"), "/bodies/0/shape"},
      // Poses.
      {"non-unit quaternion", Box(R"("pose": {"orientation": [1, 1, 0, 0]})"),
       "/bodies/0/pose/orientation"},
      {"huge quaternion", Box(R"("pose": {"orientation": [1e300, 0, 0, 0]})"),
       "/bodies/0/pose/orientation"},
      {"quaternion of 3 numbers", Box(R"("pose": {"orientation": [1, 0, 0]})"),
       "/bodies/0/pose/orientation"},
      {"both rpy and orientation",
       Box(R"("pose": {"orientation": [1, 0, 0, 0], "rpy": [0, 0, 0]})"), "/bodies/0/pose/rpy"},
      {"position beyond the limit", Box(R"("pose": {"position": [0, 0, 1e4]})"),
       "/bodies/0/pose/position/2"},
      // Mass and inertia.
      {"density and mass both given", Box(R"("density": 1000, "mass": 1)"), "/bodies/0/mass"},
      {"mass 0", Box(R"("mass": 0)"), "/bodies/0/mass"},
      {"mass -1", Box(R"("mass": -1)"), "/bodies/0/mass"},
      {"mass too large", Box(R"("mass": 1e7)"), "/bodies/0/mass"},
      {"density 0", Box(R"("density": 0)"), "/bodies/0/density"},
      {"density gives too large a mass", Box(R"("density": 1e12)"), "/bodies/0/density"},
      {"inertia without mass", Box(R"("inertia": [1, 1, 1, 0, 0, 0])"), "/bodies/0/inertia"},
      {"inertia of 3 numbers", Box(R"("mass": 1, "inertia": [1, 1, 1])"), "/bodies/0/inertia"},
      {"inertia violating the triangle inequality",
       Box(R"("mass": 1, "inertia": [0.1, 0.1, 0.3, 0, 0, 0])"), "/bodies/0/inertia"},
      {"inertia not positive definite", Box(R"("mass": 1, "inertia": [1, 1, 1, 1.5, 0, 0])"),
       "/bodies/0/inertia"},
      {"negative principal moment", Box(R"("mass": 1, "inertia": [1, -1, 1, 0, 0, 0])"),
       "/bodies/0/inertia/1"},
      {"mass ratio 1e12",
       R"({"bodies": [{"id": 1, "mass": 1e-6, )" + kBox + R"(}, {"id": 2, "mass": 1e6, )" + kBox +
           "}]}",
       "/bodies/0"},
      // Friction, gravity, ground.
      {"friction -1", Box(R"("friction": -1)"), "/bodies/0/friction"},
      {"friction 11", Box(R"("friction": 11)"), "/bodies/0/friction"},
      {"ground friction negative", Top(R"("ground": {"friction": -0.1})"), "/ground/friction"},
      {"ground wrong type", Top(R"("ground": "yes")"), "/ground"},
      {"gravity too strong", Top(R"("gravity": [0, 0, -2000])"), "/gravity"},
      {"gravity of 2 numbers", Top(R"("gravity": [0, -9.81])"), "/gravity"},
      // Demonstrations.
      {"demonstration naming an unknown body", Demos("[[1, 7]]"), "/demonstrations/0/1"},
      {"repeated body in a demonstration", Demos("[[1, 2, 1]]"), "/demonstrations/0/2"},
      {"fixed body in a demonstration", Demos("[[3, 1, 2]]"), "/demonstrations/0/0"},
      {"empty demonstration", Demos("[[1, 2], []]"), "/demonstrations/1"},
      {"demonstration id not an integer", Demos("[[1, 2.5]]"), "/demonstrations/0/1"},
      {"demonstrations not an array", Demos("{}"), "/demonstrations"},
      {"65 demonstrations", Demos("[" + Repeat("[1],", 64) + "[2]]"), "/demonstrations"},
  };
}

std::vector<std::string> BadSceneBaselines() {
  return {Box(R"("friction": 0.5)"),
          Mesh(kTetraVertices, kTetraTriangles),
          Demos("[[1, 2]]"),
          ManyBodies(64),
          ManyParts(64),
          One(R"("shape": {"type": "mesh", "mesh": "cube"})"),
          One(R"("shape": {"type": "mesh", "mesh": "open"}, "mass": 1,
               "inertia": [0.01, 0.01, 0.01, 0, 0, 0])"),
          Top(R"("ground": {"height": 0, "friction": 0.6})")};
}

}  // namespace dismantle::testing
