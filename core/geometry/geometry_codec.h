#pragma once
// SceneGeometry as bytes, to keep a scene's prepared contact geometry across restarts. Pure:
// no I/O; the store decides where the bytes live.
//
// Layout (all little-endian): "DGEO", u32 format, the bodies, then a u64 FNV-1a checksum of
// every byte before it. Doubles are stored as their IEEE-754 bits, so a round trip is exact.

#include <cstdint>
#include <string>
#include <string_view>

#include "core/common/error.h"
#include "core/geometry/body_geometry.h"

namespace dismantle {

/// Version of the byte layout below. Bump it with any change of the layout; blobs of another
/// format are refused by DecodeSceneGeometry (and rebuilt by their users).
inline constexpr uint32_t kSceneGeometryFormat = 1;

/// The bytes of `geometry`, in format kSceneGeometryFormat.
std::string EncodeSceneGeometry(const SceneGeometry& geometry);

/// Parses EncodeSceneGeometry, checking everything: the bytes may be corrupt or foreign.
/// Errors: kFailedPrecondition for a blob of another format; kInvalidArgument for anything
/// else that is not a well-formed blob (bad magic, checksum, truncation, trailing bytes,
/// indices out of range, faces of fewer than 3 vertices).
Result<SceneGeometry> DecodeSceneGeometry(std::string_view bytes);

}  // namespace dismantle
