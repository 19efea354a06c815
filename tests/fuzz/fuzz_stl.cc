// Fuzzes the STL parser, ASCII and binary: each input is an STL file, fed to ParseStl under a
// limit of 12 triangles and without a limit (mesh_fuzz_checks.h says what must hold of both).
// Binary inputs need 84 + 50 n bytes with n in the header: the seeds have that shape.

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/scene/mesh.h"
#include "tests/fuzz/mesh_fuzz_checks.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace dismantle;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  fuzz::CheckMeshParser("fuzz_stl", bytes, [](std::string_view b, const MeshLimits& limits) {
    return ParseStl(b, limits);
  });
  return 0;
}
