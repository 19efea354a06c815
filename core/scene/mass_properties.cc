#include "core/scene/mass_properties.h"

#include <cmath>
#include <limits>
#include <string>

namespace dismantle {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Inertia about the origin from the second-moment matrix C = integral of r r^T dV.
Eigen::Matrix3d InertiaFromSecondMoment(const Eigen::Matrix3d& C) {
  return C.trace() * Eigen::Matrix3d::Identity() - C;
}

}  // namespace

MassProperties BoxVolumeProperties(const Eigen::Vector3d& size) {
  MassProperties mp;
  mp.mass = size.x() * size.y() * size.z();
  const Eigen::Vector3d s2 = size.cwiseProduct(size);
  mp.I_Bcm.diagonal() << s2.y() + s2.z(), s2.x() + s2.z(), s2.x() + s2.y();
  mp.I_Bcm *= mp.mass / 12.0;
  return mp;
}

MassProperties SphereVolumeProperties(double radius) {
  MassProperties mp;
  mp.mass = 4.0 / 3.0 * kPi * radius * radius * radius;
  mp.I_Bcm = Eigen::Matrix3d::Identity() * (0.4 * mp.mass * radius * radius);
  return mp;
}

MassProperties CylinderVolumeProperties(double radius, double length) {
  MassProperties mp;
  mp.mass = kPi * radius * radius * length;
  const double transverse = mp.mass * (3.0 * radius * radius + length * length) / 12.0;
  mp.I_Bcm.diagonal() << transverse, transverse, 0.5 * mp.mass * radius * radius;
  return mp;
}

Result<MassProperties> MeshVolumeProperties(const TriangleMesh& mesh) {
  if (mesh.vertices.empty() || mesh.triangles.empty()) {
    return Fail(ErrorCode::kInvalidArgument, "mesh is empty");
  }
  const int nv = static_cast<int>(mesh.vertices.size());
  // Integrals are taken relative to the vertex centroid: for a mesh far from its origin this
  // avoids subtracting large, nearly equal numbers when moving to the centre of mass.
  Eigen::Vector3d ref = Eigen::Vector3d::Zero();
  for (const auto& v : mesh.vertices)
    ref += v;
  ref /= static_cast<double>(nv);

  // Divergence theorem: the solid is the signed sum of the tetrahedra (ref, a, b, c) over the
  // boundary triangles. For a tetrahedron with one corner at the origin and det = a.(b x c):
  //   volume = det / 6, first moment = det / 24 (a + b + c),
  //   second moment = det / 120 (a a^T + b b^T + c c^T + s s^T) with s = a + b + c.
  double six_volume = 0.0;
  Eigen::Vector3d first = Eigen::Vector3d::Zero();   // times 24
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();  // times 120
  for (const auto& tri : mesh.triangles) {
    for (int j = 0; j < 3; ++j) {
      if (tri[j] < 0 || tri[j] >= nv) {
        return Fail(ErrorCode::kInvalidArgument, "triangle index out of range");
      }
    }
    const Eigen::Vector3d a = mesh.vertices[tri[0]] - ref;
    const Eigen::Vector3d b = mesh.vertices[tri[1]] - ref;
    const Eigen::Vector3d c = mesh.vertices[tri[2]] - ref;
    const double det = a.dot(b.cross(c));
    const Eigen::Vector3d s = a + b + c;
    six_volume += det;
    first += det * s;
    second += det * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
  }
  const double volume = six_volume / 6.0;
  if (!std::isfinite(volume) || !(volume > 0.0)) {
    return Fail(ErrorCode::kInvalidArgument,
                "mesh volume " + std::to_string(volume) +
                    " is not positive (the mesh is open or oriented inwards)");
  }
  const Eigen::Vector3d p_RefCm = first / (24.0 * volume);
  const Eigen::Matrix3d C_ref = second / 120.0;
  // Shift the second moment to the centre of mass: C_cm = C_ref - V c c^T.
  Eigen::Matrix3d C_cm = C_ref - volume * p_RefCm * p_RefCm.transpose();
  C_cm = 0.5 * (C_cm + C_cm.transpose());
  MassProperties mp;
  mp.mass = volume;
  mp.p_BoBcm = ref + p_RefCm;
  mp.I_Bcm = InertiaFromSecondMoment(C_cm);
  return mp;
}

MassProperties ScaleByDensity(const MassProperties& volume, double density) {
  MassProperties mp = volume;
  mp.mass *= density;
  mp.I_Bcm *= density;
  return mp;
}

MassProperties Combine(const MassProperties& a, const MassProperties& b) {
  const double mass = a.mass + b.mass;
  if (!(mass > 0.0)) {
    MassProperties empty;
    empty.I_Bcm = a.I_Bcm + b.I_Bcm;
    return empty;
  }
  MassProperties mp;
  mp.mass = mass;
  mp.p_BoBcm = (a.mass * a.p_BoBcm + b.mass * b.p_BoBcm) / mass;
  // Parallel-axis theorem: I_about_c = I_cm + m (|d|^2 1 - d d^T), d = p_cm - c.
  auto shifted = [&mp](const MassProperties& part) {
    const Eigen::Vector3d d = part.p_BoBcm - mp.p_BoBcm;
    return Eigen::Matrix3d(part.I_Bcm + part.mass * (d.squaredNorm() * Eigen::Matrix3d::Identity() -
                                                     d * d.transpose()));
  };
  mp.I_Bcm = shifted(a) + shifted(b);
  return mp;
}

MassProperties Transform(const MassProperties& part, const Eigen::Matrix3d& R_BP,
                         const Eigen::Vector3d& p_BP) {
  MassProperties mp;
  mp.mass = part.mass;
  mp.p_BoBcm = R_BP * part.p_BoBcm + p_BP;
  mp.I_Bcm = R_BP * part.I_Bcm * R_BP.transpose();
  return mp;
}

}  // namespace dismantle
