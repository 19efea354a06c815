#pragma once
// Exact mass properties of primitives and closed triangle meshes.

#include <Eigen/Core>

#include "core/common/error.h"
#include "core/scene/mesh.h"

namespace dismantle {

/// Mass, centre of mass in the body frame, and inertia about the centre of mass in body axes.
struct MassProperties {
  double mass = 0.0;
  Eigen::Vector3d p_BoBcm = Eigen::Vector3d::Zero();
  Eigen::Matrix3d I_Bcm = Eigen::Matrix3d::Zero();
};

/// Volume properties (density 1) of a solid box with full edge lengths `size`, centred at Bo.
MassProperties BoxVolumeProperties(const Eigen::Vector3d& size);
/// Volume properties (density 1) of a solid sphere centred at Bo.
MassProperties SphereVolumeProperties(double radius);
/// Volume properties (density 1) of a solid cylinder, axis along z, centred at Bo.
MassProperties CylinderVolumeProperties(double radius, double length);
/// Volume properties (density 1) of the solid bounded by a closed, outward-oriented mesh
/// (exact volume integrals over the triangles). Errors: kInvalidArgument if the volume is not
/// positive (open or inward mesh).
Result<MassProperties> MeshVolumeProperties(const TriangleMesh& mesh);

/// Scales volume properties (density 1) by `density`.
MassProperties ScaleByDensity(const MassProperties& volume, double density);

/// Combines parts given in a common frame (parallel-axis theorem).
MassProperties Combine(const MassProperties& a, const MassProperties& b);

/// Expresses `part`, given in frame P, in frame B, where P sits at X_BP (rotation R_BP, p_BP).
MassProperties Transform(const MassProperties& part, const Eigen::Matrix3d& R_BP,
                         const Eigen::Vector3d& p_BP);

}  // namespace dismantle
