// Fuzzes the scene JSON reader: each input is the body of a scene document, fed to
// api::ParseScene (JSON syntax, types, mesh references, ValidateScene) with a resolver that knows
// one small mesh ("tet", by id or file) and nothing else. A scene that parses must survive the
// round trip the header promises: SceneToJson of it parses again and writes the same text.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <string_view>

#include "api/scene_json.h"

namespace dismantle {
namespace {

// A unit tetrahedron, outward-facing, centred near the origin.
std::shared_ptr<const TriangleMesh> Tetrahedron() {
  static const std::shared_ptr<const TriangleMesh> mesh = [] {
    auto m = std::make_shared<TriangleMesh>();
    m->vertices = {{0, 0, 0}, {0.1, 0, 0}, {0, 0.1, 0}, {0, 0, 0.1}};
    m->triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
    return m;
  }();
  return mesh;
}

Result<std::shared_ptr<const TriangleMesh>> Resolve(const MeshRef& ref) {
  if (ref.value == "tet" || ref.value == "tet.obj") return Tetrahedron();
  return Fail(ErrorCode::kNotFound, "no mesh " + ref.value, {{ref.pointer, "not found"}});
}

// Stops the run with the text that broke the promise (libFuzzer keeps the input).
[[noreturn]] void Broken(const char* what, const std::string& text) {
  std::fprintf(stderr, "fuzz_scene_json: %s\n%s\n", what, text.c_str());
  std::abort();
}

}  // namespace
}  // namespace dismantle

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace dismantle;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const MeshResolver resolver = Resolve;
  Result<Scene> first = ParseScene(text, resolver);
  if (!first) {
    // Every refusal is an invalid-argument error with a message, never anything else.
    if (first.error().code != ErrorCode::kInvalidArgument) {
      Broken("a refused scene is not kInvalidArgument", first.error().ToString());
    }
    return 0;
  }
  const std::string normalised = SceneToJson(*first);
  Result<Scene> second = ParseScene(normalised, resolver);
  if (!second) Broken("the normalised scene does not parse again", second.error().ToString());
  if (SceneToJson(*second) != normalised)
    Broken("the normalised scene is no fixed point", normalised);
  return 0;
}
