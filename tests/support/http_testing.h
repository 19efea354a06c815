#pragma once
// Small helpers shared by the end-to-end tests of the server (header-only: each test binary
// that uses them already includes nlohmann).

#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "tests/support/http_client.h"

namespace dismantle::testing {

/// The bytes of a file ("" if it cannot be read).
inline std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

/// The text of examples/<name> in the source tree.
inline std::string Example(const std::string& name) {
  return ReadText(std::string(DISMANTLE_SOURCE_DIR) + "/examples/" + name);
}

/// A reply's body as JSON (discarded, not thrown, when it is not JSON).
inline nlohmann::json Body(const HttpReply& r) {
  return nlohmann::json::parse(r.body, nullptr, false);
}

/// A closed 0.1 m cube as OBJ (the "cube" of bad_scenes.h), and the same without its last
/// triangle ("open").
inline constexpr const char* kCubeObj =
    "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nv 0 0 0.1\nv 0.1 0 0.1\nv 0 0.1 0.1\n"
    "v 0.1 0.1 0.1\nf 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\nf 3 7 8\nf 3 8 4\n"
    "f 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n";
inline constexpr const char* kOpenCubeObj =
    "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nv 0 0 0.1\nv 0.1 0 0.1\nv 0 0.1 0.1\n"
    "v 0.1 0.1 0.1\nf 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\nf 3 7 8\nf 3 8 4\n"
    "f 1 5 7\nf 1 7 3\nf 2 4 8\n";

}  // namespace dismantle::testing
