#include "server/cli_common.h"

#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <sstream>

namespace dismantle {

Result<std::string> ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Fail(ErrorCode::kNotFound, "cannot read " + path.string());
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

int ReportError(const Error& error) {
  std::fprintf(stderr, "error: %s\n", error.ToString().c_str());
  return error.code == ErrorCode::kInternal ? kExitInternal : kExitBadInput;
}

MeshResolver FileResolver(const std::filesystem::path& base) {
  return [base](const MeshRef& ref) -> Result<std::shared_ptr<const TriangleMesh>> {
    if (ref.kind == MeshRef::Kind::kId) {
      return FailField(ref.pointer,
                       "mesh ids are resolved by the server; from the command line use "
                       "\"file\": \"path.obj\"");
    }
    std::filesystem::path path(ref.value);
    if (path.is_relative()) path = base / path;
    auto bytes = ReadFile(path);
    if (!bytes) return FailField(ref.pointer, "cannot read mesh file " + path.string());
    std::string ext = path.extension().string();
    for (char& c : ext)
      c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    auto mesh = ParseMesh(*bytes, ext == ".obj" ? "obj" : ext == ".stl" ? "stl" : "");
    if (!mesh) return FailField(ref.pointer, path.string() + ": " + mesh.error().message);
    return std::make_shared<const TriangleMesh>(std::move(*mesh));
  };
}

Result<std::vector<int>> ParseIdList(const std::string& list, const std::string& flag) {
  std::vector<int> ids;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    char* end = nullptr;
    const long long id = std::strtoll(item.c_str(), &end, 10);
    if (end == item.c_str() || *end != '\0' || id < 0 || id > 1000000000) {
      return FailField(flag, "'" + item + "' is not a body id");
    }
    ids.push_back(static_cast<int>(id));
  }
  if (ids.empty()) return FailField(flag, "names no body");
  return ids;
}

Result<Scene> LoadScene(const std::string& file) {
  auto text = ReadFile(file);
  if (!text) return tl::unexpected(text.error());
  return ParseScene(*text, FileResolver(std::filesystem::path(file).parent_path()));
}

// Parses "1,2,5" into body ids and then a mask; fixed bodies are accepted (always present).

}  // namespace dismantle
