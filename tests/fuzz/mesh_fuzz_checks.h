#pragma once
// What the OBJ and STL fuzzers check of a parse: the limited parse and the unlimited one agree,
// the limit holds, and a parsed mesh is well formed (indices in range, finite vertices), so
// AnalyzeMesh accepts it. A broken promise aborts, and libFuzzer keeps the input.

#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string_view>

#include "core/scene/mesh.h"

namespace dismantle::fuzz {

/// Small enough that short inputs cross it, so that the limit checks are explored.
inline constexpr int64_t kFuzzMaxTriangles = 12;

[[noreturn]] inline void Broken(const char* target, const char* what) {
  std::fprintf(stderr, "%s: %s\n", target, what);
  std::abort();
}

/// Parses `bytes` with `parse` under kFuzzMaxTriangles and without a limit, and checks both.
inline void CheckMeshParser(
    const char* target, std::string_view bytes,
    const std::function<Result<TriangleMesh>(std::string_view, const MeshLimits&)>& parse) {
  MeshLimits limited;
  limited.max_triangles = kFuzzMaxTriangles;
  const Result<TriangleMesh> small = parse(bytes, limited);
  const Result<TriangleMesh> full = parse(bytes, MeshLimits{});
  for (const Result<TriangleMesh>* r : {&small, &full}) {
    if (!*r) {
      if (r->error().code != ErrorCode::kInvalidArgument) Broken(target, "not kInvalidArgument");
      continue;
    }
    if ((*r)->triangles.empty()) Broken(target, "a parsed mesh without triangles");
    if (!AnalyzeMesh(**r)) Broken(target, "AnalyzeMesh refuses a parsed mesh");
  }
  if (!small) return;
  if (static_cast<int64_t>(small->triangles.size()) > kFuzzMaxTriangles) {
    Broken(target, "the triangle limit did not hold");
  }
  if (!full) Broken(target, "accepted under a limit, refused without one");
  if (small->vertices != full->vertices || small->triangles != full->triangles) {
    Broken(target, "the limit changed the parsed mesh");
  }
}

}  // namespace dismantle::fuzz
