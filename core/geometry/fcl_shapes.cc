#include "core/geometry/fcl_shapes.h"

#include <vector>

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/cylinder.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/math/bv/OBBRSS.h>

namespace dismantle {

fcl::Transform3d ToFcl(const Pose& X) {
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  tf.linear() = X.q.normalized().toRotationMatrix();
  tf.translation() = X.p;
  return tf;
}

std::shared_ptr<fcl::CollisionGeometryd> MakeFclGeometry(const PrimitiveShape& shape) {
  if (const auto* box = std::get_if<BoxShape>(&shape)) {
    return std::make_shared<fcl::Boxd>(box->size);
  }
  if (const auto* sphere = std::get_if<SphereShape>(&shape)) {
    return std::make_shared<fcl::Sphered>(sphere->radius);
  }
  if (const auto* cyl = std::get_if<CylinderShape>(&shape)) {
    return std::make_shared<fcl::Cylinderd>(cyl->radius, cyl->length);
  }
  const auto& mesh = std::get<MeshShape>(shape);
  if (!mesh.mesh || mesh.mesh->triangles.empty()) return nullptr;
  std::vector<fcl::Triangle> triangles;
  triangles.reserve(mesh.mesh->triangles.size());
  for (const auto& t : mesh.mesh->triangles)
    triangles.emplace_back(t[0], t[1], t[2]);
  auto model = std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>();
  model->beginModel(static_cast<int>(triangles.size()),
                    static_cast<int>(mesh.mesh->vertices.size()));
  model->addSubModel(mesh.mesh->vertices, triangles);
  model->endModel();
  model->computeLocalAABB();
  return model;
}

}  // namespace dismantle
