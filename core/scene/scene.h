#pragma once
// The immutable scene model: bodies with shapes, poses and materials, ground, gravity and
// demonstrations. Built by api/ from JSON, validated by ValidateScene, read by everything else.
// C++17-clean: the Simbody library includes it.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <Eigen/Core>

#include "core/scene/mass_properties.h"
#include "core/scene/mesh.h"
#include "core/scene/pose.h"

namespace dismantle {

/// A box with full edge lengths `size`, centred at the body origin.
struct BoxShape {
  Eigen::Vector3d size = Eigen::Vector3d::Ones();
};
/// A sphere centred at the body origin.
struct SphereShape {
  double radius = 0.5;
};
/// A solid cylinder with its axis along the body z axis, centred at the body origin.
struct CylinderShape {
  double radius = 0.5;
  double length = 1.0;
};
/// A triangle mesh in body coordinates (after `scale`). `mesh_id` or `file` record where it came
/// from (empty for inline meshes); `mesh` holds the resolved, scaled vertices.
struct MeshShape {
  std::string mesh_id;
  std::string file;
  double scale = 1.0;
  std::shared_ptr<const TriangleMesh> mesh;
};

/// A shape that can be part of a compound.
using PrimitiveShape = std::variant<BoxShape, SphereShape, CylinderShape, MeshShape>;

/// One part of a compound shape, posed in the body frame.
struct CompoundPart {
  PrimitiveShape shape;
  Pose X_BP;
};
/// A rigid union of parts (a user's own convex decomposition of a non-convex part).
struct CompoundShape {
  std::vector<CompoundPart> parts;
};

using Shape = std::variant<BoxShape, SphereShape, CylinderShape, MeshShape, CompoundShape>;

/// One rigid body. Mass properties are filled in by ValidateScene from `density` or the explicit
/// mass (and optional inertia) the user gave.
struct Body {
  int id = 0;
  std::string name;
  Shape shape;
  Pose X_WB;
  std::optional<double> density;           ///< kg/m^3
  std::optional<double> mass;              ///< explicit mass, kg
  std::optional<Eigen::Vector3d> p_BoBcm;  ///< explicit centre of mass, body frame
  std::optional<Eigen::Matrix3d> inertia;  ///< explicit inertia about the centre of mass
  double friction = 0.6;
  bool fixed = false;
  MassProperties mass_properties;  ///< computed
};

/// The ground: the plane z = height, with its own friction.
struct Ground {
  bool enabled = true;
  double height = 0.0;
  double friction = 0.6;
};

/// A scene as stored and simulated. Bodies are addressed in masks by their index in `bodies`.
struct Scene {
  std::string name;
  std::vector<Body> bodies;
  Ground ground;
  Eigen::Vector3d gravity = Eigen::Vector3d(0, 0, -9.81);
  /// Assembly demonstrations, each a list of body ids in assembly order.
  std::vector<std::vector<int>> demonstrations;

  /// Index of the body with `id`, or -1.
  int IndexOf(int id) const;
  /// Mask of all non-fixed bodies (the root configuration).
  uint64_t MovableMask() const;
  /// The demonstrations as body indices (ids a validated scene guarantees; unknown ids give -1).
  std::vector<std::vector<int>> DemonstrationIndices() const;
};

/// Maximum number of bodies in a scene: masks are 64-bit.
inline constexpr int kMaxBodies = 64;

}  // namespace dismantle
