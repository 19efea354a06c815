#pragma once
// Small helpers shared by the end-to-end tests of the server (header-only: each test binary
// that uses them already includes nlohmann).

#include <chrono>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "tests/support/http_client.h"

namespace dismantle::testing {

/// The bytes of a file ("" if it cannot be read).
/// Seconds of the steady clock since `start`.
inline double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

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

/// Polls GET /v1/jobs/{id} until the job is final (neither queued nor running) or `timeout_s`
/// passes; returns the last job read.
inline nlohmann::json WaitForJob(HttpClient& http, const std::string& id, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  nlohmann::json job;
  while (std::chrono::steady_clock::now() < deadline) {
    job = Body(http.Get("/v1/jobs/" + id));
    const std::string state = job.value("state", "");
    if (state != "queued" && state != "running") return job;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return job;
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
