#include "core/geometry/geometry_codec.h"

#include <array>
#include <cstring>
#include <vector>

namespace dismantle {
namespace {

constexpr char kMagic[4] = {'D', 'G', 'E', 'O'};

uint64_t Fnv1a(std::string_view bytes) {
  uint64_t hash = 1469598103934665603ULL;
  for (unsigned char c : bytes) {
    hash ^= c;
    hash *= 1099511628211ULL;
  }
  return hash;
}

class Writer {
 public:
  void U32(uint32_t v) { Bytes(v, 4); }
  void U64(uint64_t v) { Bytes(v, 8); }
  void I32(int v) { U32(static_cast<uint32_t>(v)); }
  void F64(double v) {
    uint64_t bits = 0;
    std::memcpy(&bits, &v, sizeof(bits));
    U64(bits);
  }
  void Vec(const Eigen::Vector3d& v) {
    F64(v.x());
    F64(v.y());
    F64(v.z());
  }
  void Count(size_t n) { U32(static_cast<uint32_t>(n)); }
  std::string& out() { return out_; }

 private:
  void Bytes(uint64_t v, int n) {
    for (int i = 0; i < n; ++i)
      out_.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  }
  std::string out_;
};

// Reads with bounds checks; after the first failure every read returns 0 and ok() is false.
class Reader {
 public:
  explicit Reader(std::string_view bytes) : bytes_(bytes) {}
  uint32_t U32() { return static_cast<uint32_t>(Bytes(4)); }
  uint64_t U64() { return Bytes(8); }
  int I32() { return static_cast<int>(U32()); }
  double F64() {
    const uint64_t bits = U64();
    double v = 0.0;
    std::memcpy(&v, &bits, sizeof(v));
    return v;
  }
  Eigen::Vector3d Vec() {
    const double x = F64();
    const double y = F64();
    const double z = F64();
    return {x, y, z};
  }
  // A count of items of at least `min_bytes` each: refused if the rest cannot hold them (so a
  // corrupt count never allocates gigabytes).
  size_t Count(size_t min_bytes) {
    const uint32_t n = U32();
    if (static_cast<uint64_t>(n) * min_bytes > bytes_.size() - pos_) ok_ = false;
    return ok_ ? n : 0;
  }
  void Fail() { ok_ = false; }
  bool ok() const { return ok_; }
  bool done() const { return pos_ == bytes_.size(); }

 private:
  uint64_t Bytes(int n) {
    if (!ok_ || bytes_.size() - pos_ < static_cast<size_t>(n)) {
      ok_ = false;
      return 0;
    }
    uint64_t v = 0;
    for (int i = 0; i < n; ++i)
      v |= static_cast<uint64_t>(static_cast<unsigned char>(bytes_[pos_ + i])) << (8 * i);
    pos_ += n;
    return v;
  }
  std::string_view bytes_;
  size_t pos_ = 0;
  bool ok_ = true;
};

void WritePiece(const ConvexPolytope& piece, Writer* w) {
  w->Count(piece.vertices.size());
  for (const Eigen::Vector3d& v : piece.vertices)
    w->Vec(v);
  w->Count(piece.faces.size());
  for (const ConvexPolytope::Face& face : piece.faces) {
    w->Count(face.loop.size());
    for (int i : face.loop)
      w->I32(i);
    w->Vec(face.normal);
    w->F64(face.offset);
  }
  w->Count(piece.edges.size());
  for (const std::array<int, 2>& e : piece.edges) {
    w->I32(e[0]);
    w->I32(e[1]);
  }
  w->Vec(piece.centroid);
  w->F64(piece.radius);
}

void ReadPiece(Reader* r, ConvexPolytope* piece) {
  const int vertices = static_cast<int>(r->Count(24));
  for (int i = 0; i < vertices; ++i)
    piece->vertices.push_back(r->Vec());
  auto index = [r, vertices](int i) {
    if (i < 0 || i >= vertices) r->Fail();
    return i;
  };
  const size_t faces = r->Count(4 + 32);
  for (size_t f = 0; f < faces && r->ok(); ++f) {
    ConvexPolytope::Face face;
    const size_t loop = r->Count(4);
    if (loop < 3) r->Fail();
    for (size_t k = 0; k < loop; ++k)
      face.loop.push_back(index(r->I32()));
    face.normal = r->Vec();
    face.offset = r->F64();
    piece->faces.push_back(std::move(face));
  }
  const size_t edges = r->Count(8);
  for (size_t e = 0; e < edges && r->ok(); ++e) {
    const int a = index(r->I32());
    const int b = index(r->I32());
    piece->edges.push_back({a, b});
  }
  piece->centroid = r->Vec();
  piece->radius = r->F64();
}

}  // namespace

std::string EncodeSceneGeometry(const SceneGeometry& geometry) {
  Writer w;
  w.out().append(kMagic, sizeof(kMagic));
  w.U32(kSceneGeometryFormat);
  w.Count(geometry.bodies.size());
  for (const BodyGeometry& body : geometry.bodies) {
    w.Count(body.pieces.size());
    for (const ConvexPolytope& piece : body.pieces)
      WritePiece(piece, &w);
    w.Count(body.spheres.size());
    for (const BodySphere& s : body.spheres) {
      w.Vec(s.center);
      w.F64(s.radius);
    }
    w.Vec(body.center);
    w.F64(body.radius);
    w.F64(body.size);
  }
  w.U64(Fnv1a(w.out()));
  return std::move(w.out());
}

Result<SceneGeometry> DecodeSceneGeometry(std::string_view bytes) {
  if (bytes.size() < sizeof(kMagic) + 4 + 8 ||
      std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    return Fail(ErrorCode::kInvalidArgument, "not a scene geometry blob");
  }
  Reader header(bytes.substr(sizeof(kMagic), 4));
  const uint32_t format = header.U32();
  if (format != kSceneGeometryFormat) {
    return Fail(ErrorCode::kFailedPrecondition, "scene geometry blob of format " +
                                                    std::to_string(format) + ", this build reads " +
                                                    std::to_string(kSceneGeometryFormat));
  }
  const std::string_view body = bytes.substr(0, bytes.size() - 8);
  Reader tail(bytes.substr(bytes.size() - 8));
  if (tail.U64() != Fnv1a(body)) {
    return Fail(ErrorCode::kInvalidArgument, "scene geometry blob fails its checksum");
  }
  Reader r(body.substr(sizeof(kMagic) + 4));
  SceneGeometry geometry;
  const size_t bodies = r.Count(4 + 4 + 40);
  geometry.bodies.resize(bodies);
  for (BodyGeometry& out : geometry.bodies) {
    const size_t pieces = r.Count(4 + 4 + 4 + 32);
    out.pieces.resize(pieces);
    for (ConvexPolytope& piece : out.pieces)
      ReadPiece(&r, &piece);
    const size_t spheres = r.Count(32);
    for (size_t s = 0; s < spheres; ++s) {
      BodySphere sphere;
      sphere.center = r.Vec();
      sphere.radius = r.F64();
      out.spheres.push_back(sphere);
    }
    out.center = r.Vec();
    out.radius = r.F64();
    out.size = r.F64();
    if (!r.ok()) break;
  }
  if (!r.ok() || !r.done()) {
    return Fail(ErrorCode::kInvalidArgument, "scene geometry blob is truncated or malformed");
  }
  return geometry;
}

}  // namespace dismantle
