#include "core/scene/mesh.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <unordered_map>

#include <Eigen/Geometry>

namespace dismantle {
namespace {

// At most this many index violations are listed; a broken mesh would otherwise produce millions.
constexpr int kMaxListedViolations = 20;

std::string Ptr(const std::string& base, const char* member, size_t i, int j) {
  return base + "/" + member + "/" + std::to_string(i) + "/" + std::to_string(j);
}

// Parses one finite double from `token`; the whole token must be consumed.
bool ParseFiniteDouble(std::string_view token, double* out) {
  if (token.empty()) return false;
  // from_chars does not accept a leading '+', which some exporters write.
  if (token.front() == '+') token.remove_prefix(1);
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data(), end, *out);
  return ec == std::errc() && ptr == end && std::isfinite(*out);
}

bool ParseInt(std::string_view token, long long* out) {
  if (token.empty()) return false;
  if (token.front() == '+') token.remove_prefix(1);
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data(), end, *out);
  return ec == std::errc() && ptr == end;
}

// Splits `line` at blanks into tokens (views into `line`).
std::vector<std::string_view> SplitBlanks(std::string_view line) {
  std::vector<std::string_view> tokens;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r' ||
                               line[i] == '\v' || line[i] == '\f')) {
      ++i;
    }
    size_t j = i;
    while (j < line.size() && !(line[j] == ' ' || line[j] == '\t' || line[j] == '\r' ||
                                line[j] == '\v' || line[j] == '\f')) {
      ++j;
    }
    if (j > i) tokens.push_back(line.substr(i, j - i));
    i = j;
  }
  return tokens;
}

tl::unexpected<Error> LineError(size_t line, const std::string& detail) {
  return Fail(ErrorCode::kInvalidArgument, "line " + std::to_string(line) + ": " + detail);
}

// Maps exactly coincident points to one index (STL stores each triangle's corners separately).
class VertexWelder {
 public:
  int Add(Eigen::Vector3d p) {
    // +0.0 folds -0.0 into 0.0 so that the two compare (and hash) equal.
    for (int k = 0; k < 3; ++k)
      p[k] += 0.0;
    Key key{p.x(), p.y(), p.z()};
    auto [it, inserted] = index_.try_emplace(key, static_cast<int>(mesh_.vertices.size()));
    if (inserted) mesh_.vertices.push_back(p);
    return it->second;
  }
  void AddTriangle(int a, int b, int c) { mesh_.triangles.push_back({a, b, c}); }
  TriangleMesh Take() { return std::move(mesh_); }

 private:
  struct Key {
    double x, y, z;
    bool operator==(const Key& o) const { return x == o.x && y == o.y && z == o.z; }
  };
  struct KeyHash {
    size_t operator()(const Key& k) const {
      uint64_t h = 1469598103934665603ull;
      for (double d : {k.x, k.y, k.z}) {
        uint64_t bits;
        std::memcpy(&bits, &d, sizeof bits);
        h = (h ^ bits) * 1099511628211ull;
        h ^= h >> 29;
      }
      return static_cast<size_t>(h);
    }
  };
  TriangleMesh mesh_;
  std::unordered_map<Key, int, KeyHash> index_;
};

bool StartsWithSolid(std::string_view bytes) {
  size_t i = 0;
  while (i < bytes.size() &&
         (bytes[i] == ' ' || bytes[i] == '\t' || bytes[i] == '\r' || bytes[i] == '\n')) {
    ++i;
  }
  return bytes.substr(i, 5) == "solid";
}

bool IsBinaryStlSize(std::string_view bytes) {
  if (bytes.size() < 84) return false;
  uint32_t count;
  std::memcpy(&count, bytes.data() + 80, sizeof count);
  return 84 + 50 * static_cast<uint64_t>(count) == bytes.size();
}

float ReadFloatLe(const char* p) {
  // STL is little-endian; assemble the bits explicitly so big-endian hosts also work.
  const auto* u = reinterpret_cast<const unsigned char*>(p);
  const uint32_t bits =
      uint32_t{u[0]} | uint32_t{u[1]} << 8 | uint32_t{u[2]} << 16 | uint32_t{u[3]} << 24;
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

// The error of a mesh over its triangle limit.
Error TooManyTriangles(const MeshLimits& limits) {
  return Error{
      ErrorCode::kInvalidArgument,
      "more than " + std::to_string(limits.max_triangles) + " triangles (the limit of a mesh)",
      {}};
}

bool OverTriangles(const MeshLimits& limits, uint64_t triangles) {
  return limits.max_triangles >= 0 && triangles > static_cast<uint64_t>(limits.max_triangles);
}

Result<TriangleMesh> ParseBinaryStl(std::string_view bytes, const MeshLimits& limits) {
  const auto* u = reinterpret_cast<const unsigned char*>(bytes.data() + 80);
  const uint32_t count =
      uint32_t{u[0]} | uint32_t{u[1]} << 8 | uint32_t{u[2]} << 16 | uint32_t{u[3]} << 24;
  if (OverTriangles(limits, count)) return tl::unexpected(TooManyTriangles(limits));
  if (84 + 50 * static_cast<uint64_t>(count) != bytes.size()) {
    return Fail(ErrorCode::kInvalidArgument,
                "binary STL: header says " + std::to_string(count) + " triangles, which needs " +
                    std::to_string(84 + 50 * static_cast<uint64_t>(count)) + " bytes, got " +
                    std::to_string(bytes.size()));
  }
  if (count == 0) return Fail(ErrorCode::kInvalidArgument, "binary STL: no triangles");
  VertexWelder welder;
  for (uint32_t t = 0; t < count; ++t) {
    // Each record: normal (ignored), three corners, a 2-byte attribute count (ignored).
    const char* rec = bytes.data() + 84 + 50 * static_cast<size_t>(t);
    int idx[3];
    for (int c = 0; c < 3; ++c) {
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k) {
        const float f = ReadFloatLe(rec + 12 + 12 * c + 4 * k);
        if (!std::isfinite(f)) {
          return Fail(ErrorCode::kInvalidArgument,
                      "binary STL: triangle " + std::to_string(t) + " has a non-finite coordinate");
        }
        p[k] = f;
      }
      idx[c] = welder.Add(p);
    }
    welder.AddTriangle(idx[0], idx[1], idx[2]);
  }
  return welder.Take();
}

// A whitespace tokenizer that remembers the line of each token, for error messages.
class StlTokens {
 public:
  explicit StlTokens(std::string_view text) : text_(text) {}

  bool Next(std::string_view* token) {
    while (pos_ < text_.size() && IsSpace(text_[pos_])) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= text_.size()) return false;
    const size_t start = pos_;
    while (pos_ < text_.size() && !IsSpace(text_[pos_]))
      ++pos_;
    *token = text_.substr(start, pos_ - start);
    return true;
  }
  // Skips the remainder of the current line (the free-form solid name).
  void SkipLine() {
    while (pos_ < text_.size() && text_[pos_] != '\n')
      ++pos_;
  }
  size_t line() const { return line_; }

 private:
  static bool IsSpace(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
  }
  std::string_view text_;
  size_t pos_ = 0;
  size_t line_ = 1;
};

Result<TriangleMesh> ParseAsciiStl(std::string_view text, const MeshLimits& limits) {
  StlTokens tokens(text);
  std::string_view tok;
  if (!tokens.Next(&tok) || tok != "solid") {
    return Fail(ErrorCode::kInvalidArgument, "ASCII STL must start with \"solid\"");
  }
  tokens.SkipLine();
  VertexWelder welder;
  size_t facets = 0;
  uint64_t triangles = 0;
  auto expect = [&](std::string_view word) -> bool {
    return tokens.Next(&tok) && tok == word;
  };
  auto read3 = [&](Eigen::Vector3d* p) -> bool {
    for (int k = 0; k < 3; ++k) {
      if (!tokens.Next(&tok) || !ParseFiniteDouble(tok, &(*p)[k])) return false;
    }
    return true;
  };
  bool ended = false;
  while (tokens.Next(&tok)) {
    if (tok == "endsolid") {
      ended = true;
      break;
    }
    if (tok != "facet") return LineError(tokens.line(), "expected \"facet\" or \"endsolid\"");
    Eigen::Vector3d normal;
    if (!expect("normal") || !read3(&normal)) {
      return LineError(tokens.line(), "expected \"normal\" and 3 finite numbers");
    }
    if (!expect("outer") || !expect("loop")) {
      return LineError(tokens.line(), "expected \"outer loop\"");
    }
    std::vector<int> loop;
    while (true) {
      if (!tokens.Next(&tok)) return LineError(tokens.line(), "unexpected end in a facet");
      if (tok == "endloop") break;
      if (tok != "vertex") return LineError(tokens.line(), "expected \"vertex\" or \"endloop\"");
      Eigen::Vector3d p;
      if (!read3(&p)) return LineError(tokens.line(), "expected 3 finite numbers after vertex");
      if (OverTriangles(limits, triangles + loop.size())) {
        return tl::unexpected(TooManyTriangles(limits));
      }
      loop.push_back(welder.Add(p));
    }
    if (!expect("endfacet")) return LineError(tokens.line(), "expected \"endfacet\"");
    if (loop.size() < 3) return LineError(tokens.line(), "a facet needs at least 3 vertices");
    triangles += loop.size() - 2;
    if (OverTriangles(limits, triangles)) return tl::unexpected(TooManyTriangles(limits));
    for (size_t k = 1; k + 1 < loop.size(); ++k)
      welder.AddTriangle(loop[0], loop[k], loop[k + 1]);
    ++facets;
  }
  if (!ended) return LineError(tokens.line(), "missing \"endsolid\"");
  if (facets == 0) return Fail(ErrorCode::kInvalidArgument, "ASCII STL: no facets");
  return welder.Take();
}

}  // namespace

Result<MeshReport> AnalyzeMesh(const TriangleMesh& mesh, const std::string& pointer) {
  std::vector<FieldViolation> violations;
  const size_t nv = mesh.vertices.size();
  for (size_t i = 0; i < nv && violations.size() < kMaxListedViolations; ++i) {
    for (int k = 0; k < 3; ++k) {
      if (!std::isfinite(mesh.vertices[i][k])) {
        violations.push_back({Ptr(pointer, "vertices", i, k), "expected a finite number"});
      }
    }
  }
  for (size_t t = 0; t < mesh.triangles.size() && violations.size() < kMaxListedViolations; ++t) {
    for (int j = 0; j < 3; ++j) {
      const int v = mesh.triangles[t][j];
      if (v < 0 || static_cast<size_t>(v) >= nv) {
        violations.push_back({Ptr(pointer, "triangles", t, j), "vertex index " + std::to_string(v) +
                                                                   " out of range [0, " +
                                                                   std::to_string(nv) + ")"});
      }
    }
  }
  if (!violations.empty()) {
    std::string message =
        "invalid mesh: " + violations.front().pointer + ": " + violations.front().detail;
    return Fail(ErrorCode::kInvalidArgument, std::move(message), std::move(violations));
  }

  MeshReport report;
  report.triangles = static_cast<int>(mesh.triangles.size());

  // Degeneracy is relative to the mesh's size, so that millimetre and kilometre meshes agree.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const auto& v : mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  const double diag2 = nv == 0 ? 0.0 : (hi - lo).squaredNorm();
  const double min_area = 1e-12 * diag2;

  // Each edge use is recorded as (undirected key, forward?) and then counted after a sort.
  std::vector<std::pair<uint64_t, bool>> uses;
  uses.reserve(mesh.triangles.size() * 3);
  double six_volume = 0.0;
  // Volume relative to a point near the mesh reduces cancellation for far-away meshes.
  const Eigen::Vector3d origin = nv == 0 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(lo);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    const Eigen::Vector3d a = mesh.vertices[tri[0]] - origin;
    const Eigen::Vector3d b = mesh.vertices[tri[1]] - origin;
    const Eigen::Vector3d c = mesh.vertices[tri[2]] - origin;
    const double area = 0.5 * (b - a).cross(c - a).norm();
    const bool repeated = tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2];
    if (repeated || !(area > min_area)) {
      if (report.degenerate_triangles == 0) report.first_degenerate = static_cast<int>(t);
      ++report.degenerate_triangles;
    }
    six_volume += a.dot(b.cross(c));
    if (repeated) continue;
    for (int j = 0; j < 3; ++j) {
      const uint32_t u = static_cast<uint32_t>(tri[j]);
      const uint32_t w = static_cast<uint32_t>(tri[(j + 1) % 3]);
      const bool forward = u < w;
      const uint64_t key = forward ? (uint64_t{u} << 32 | w) : (uint64_t{w} << 32 | u);
      uses.emplace_back(key, forward);
    }
  }
  std::sort(uses.begin(), uses.end());
  for (size_t i = 0; i < uses.size();) {
    size_t j = i;
    int forward = 0;
    while (j < uses.size() && uses[j].first == uses[i].first) {
      forward += uses[j].second ? 1 : 0;
      ++j;
    }
    const int count = static_cast<int>(j - i);
    if (count == 1) {
      ++report.boundary_edges;
    } else if (count > 2) {
      ++report.non_manifold_edges;
    } else if (forward != 1) {
      ++report.inconsistent_edges;
    }
    i = j;
  }
  report.signed_volume = six_volume / 6.0;
  report.watertight = report.triangles > 0 && report.boundary_edges == 0 &&
                      report.non_manifold_edges == 0 && report.inconsistent_edges == 0;
  return report;
}

void DropUnusedVertices(TriangleMesh* mesh) {
  std::vector<int> index(mesh->vertices.size(), -1);
  for (const std::array<int, 3>& t : mesh->triangles) {
    for (int v : t)
      index[static_cast<size_t>(v)] = 0;
  }
  int kept = 0;
  for (int& i : index) {
    if (i == 0) i = kept++;
  }
  if (kept == static_cast<int>(mesh->vertices.size())) return;
  std::vector<Eigen::Vector3d> vertices(static_cast<size_t>(kept));
  for (size_t v = 0; v < index.size(); ++v) {
    if (index[v] >= 0) vertices[static_cast<size_t>(index[v])] = mesh->vertices[v];
  }
  mesh->vertices = std::move(vertices);
  for (std::array<int, 3>& t : mesh->triangles) {
    for (int& v : t)
      v = index[static_cast<size_t>(v)];
  }
}

// The number of blank-separated words of `line`, counted without splitting it (an OBJ face of
// millions of references would otherwise cost its split first).
size_t CountWords(std::string_view line) {
  size_t words = 0;
  bool in_word = false;
  for (char c : line) {
    const bool blank = c == ' ' || c == '\t' || c == '\r';
    if (!blank && !in_word) ++words;
    in_word = !blank;
  }
  return words;
}

Result<TriangleMesh> ParseObj(std::string_view text, const MeshLimits& limits) {
  TriangleMesh mesh;
  size_t line_no = 0;
  size_t pos = 0;
  std::vector<int> polygon;
  while (pos < text.size()) {
    ++line_no;
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    const size_t hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
    // A face of n references makes n - 2 triangles: over the limit, it stops here.
    if (limits.max_triangles >= 0 && line.size() > 64) {
      const size_t words = CountWords(line);
      if (words > 3 && OverTriangles(limits, mesh.triangles.size() + (words - 3))) {
        return LineError(line_no, TooManyTriangles(limits).message);
      }
    }
    const std::vector<std::string_view> tokens = SplitBlanks(line);
    if (tokens.empty()) continue;
    if (tokens[0] == "v") {
      // "v x y z [w]"; a trailing w (or colour, written by some tools) is ignored.
      if (tokens.size() < 4) return LineError(line_no, "a vertex needs 3 coordinates");
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k) {
        if (!ParseFiniteDouble(tokens[1 + k], &p[k])) {
          return LineError(
              line_no, "coordinate \"" + std::string(tokens[1 + k]) + "\" is not a finite number");
        }
      }
      for (size_t k = 4; k < tokens.size(); ++k) {
        double ignored;
        if (!ParseFiniteDouble(tokens[k], &ignored)) {
          return LineError(line_no, "\"" + std::string(tokens[k]) + "\" is not a finite number");
        }
      }
      if (mesh.vertices.size() >= static_cast<size_t>(std::numeric_limits<int>::max())) {
        return LineError(line_no, "too many vertices");
      }
      if (limits.max_triangles >= 0 &&
          mesh.vertices.size() >= 3 * static_cast<uint64_t>(limits.max_triangles)) {
        return LineError(line_no, "more than " + std::to_string(3 * limits.max_triangles) +
                                      " vertices, three per triangle of the limit of " +
                                      std::to_string(limits.max_triangles));
      }
      mesh.vertices.push_back(p);
    } else if (tokens[0] == "f") {
      if (tokens.size() < 4) return LineError(line_no, "a face needs at least 3 vertices");
      polygon.clear();
      const long long count = static_cast<long long>(mesh.vertices.size());
      for (size_t k = 1; k < tokens.size(); ++k) {
        // "i", "i/t", "i//n" or "i/t/n": only the vertex index matters.
        std::string_view ref = tokens[k];
        const size_t slash = ref.find('/');
        std::string_view vertex = slash == std::string_view::npos ? ref : ref.substr(0, slash);
        long long index;
        if (!ParseInt(vertex, &index) || index == 0) {
          return LineError(line_no, "bad vertex reference \"" + std::string(ref) + "\"");
        }
        // Negative indices count back from the last vertex defined so far.
        const long long resolved = index > 0 ? index - 1 : count + index;
        if (resolved < 0 || resolved >= count) {
          return LineError(line_no, "vertex reference " + std::to_string(index) +
                                        " out of range (" + std::to_string(count) +
                                        " vertices defined so far)");
        }
        polygon.push_back(static_cast<int>(resolved));
      }
      if (OverTriangles(limits, mesh.triangles.size() + polygon.size() - 2)) {
        return LineError(line_no, TooManyTriangles(limits).message);
      }
      for (size_t k = 1; k + 1 < polygon.size(); ++k) {
        mesh.triangles.push_back({polygon[0], polygon[k], polygon[k + 1]});
      }
    }
    // Every other record (vt, vn, g, o, s, usemtl, mtllib, l, ...) carries nothing we need.
  }
  if (mesh.triangles.empty()) return Fail(ErrorCode::kInvalidArgument, "OBJ: no faces");
  DropUnusedVertices(&mesh);
  return mesh;
}

Result<TriangleMesh> ParseStl(std::string_view bytes, const MeshLimits& limits) {
  // The size rule wins: binary files from some exporters also begin with "solid".
  if (IsBinaryStlSize(bytes)) return ParseBinaryStl(bytes, limits);
  if (StartsWithSolid(bytes)) return ParseAsciiStl(bytes, limits);
  if (bytes.size() >= 84) return ParseBinaryStl(bytes, limits);  // reports the size mismatch
  return Fail(ErrorCode::kInvalidArgument,
              "STL: too short (" + std::to_string(bytes.size()) + " bytes) and not ASCII");
}

Result<TriangleMesh> ParseMesh(std::string_view bytes, std::string_view format,
                               const MeshLimits& limits) {
  std::string lower(format);
  for (char& c : lower)
    c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (lower == "obj") return ParseObj(bytes, limits);
  if (lower == "stl") return ParseStl(bytes, limits);
  if (!lower.empty()) {
    return Fail(ErrorCode::kInvalidArgument,
                "unknown mesh format \"" + std::string(format) + "\" (expected obj or stl)");
  }
  if (IsBinaryStlSize(bytes) || StartsWithSolid(bytes)) return ParseStl(bytes, limits);
  // OBJ is text: a NUL byte in the first kilobyte means a binary file, i.e. a broken STL.
  if (bytes.substr(0, 1024).find('\0') != std::string_view::npos) return ParseStl(bytes, limits);
  return ParseObj(bytes, limits);
}

}  // namespace dismantle
