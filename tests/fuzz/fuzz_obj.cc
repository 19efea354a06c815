// Fuzzes the Wavefront OBJ parser: each input is an OBJ file, fed to ParseObj under a limit of
// 12 triangles and without a limit (mesh_fuzz_checks.h says what must hold of both), and to
// ParseMesh's format sniffing.

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/scene/mesh.h"
#include "tests/fuzz/mesh_fuzz_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace dismantle;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  fuzz::CheckMeshParser("fuzz_obj", bytes, [](std::string_view b, const MeshLimits& limits) {
    return ParseObj(b, limits);
  });
  MeshLimits limits;
  limits.max_triangles = fuzz::kFuzzMaxTriangles;
  (void)ParseMesh(bytes, "", limits);
  return 0;
}
