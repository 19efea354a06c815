#pragma once
// Scene shapes as FCL collision geometry, shared by the contact graph and the motion planner.
// Internal to the .cc files that already include FCL (its headers are heavy).

#include <memory>

#include <fcl/geometry/collision_geometry.h>
#include <fcl/math/geometry.h>

#include "core/scene/pose.h"
#include "core/scene/scene.h"

namespace dismantle {

/// The FCL transform of pose X (the quaternion normalised).
fcl::Transform3d ToFcl(const Pose& X);

/// A box, sphere, cylinder or OBBRSS mesh model of `shape`, in the shape's frame; nullptr for a
/// mesh without geometry (unresolved or without triangles).
std::shared_ptr<fcl::CollisionGeometryd> MakeFclGeometry(const PrimitiveShape& shape);

}  // namespace dismantle
