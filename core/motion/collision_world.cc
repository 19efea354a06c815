// Collision worlds with FCL 0.7: shapes built once per scene (meshes as OBBRSS trees), posed per
// configuration, each obstacle shape registered on its own in a DynamicAABBTreeCollisionManager
// (0.2 us per broad-phase query against 40-70 us for one merged mesh, research §3.2). The ground
// is handled analytically (lowest point of the moving body), not as an FCL half-space.

#include "core/motion/collision_world.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <fcl/broadphase/broadphase_dynamic_AABB_tree.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/distance.h>

#include "core/geometry/fcl_shapes.h"

namespace dismantle {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

// One shape of a body in the body frame.
struct MotionPart {
  std::shared_ptr<fcl::CollisionGeometryd> geometry;
  PrimitiveShape shape;
  Pose X_BP;
  std::vector<Eigen::Vector3d> corners_P;  // corners of the shape's own box (conservative hull)
};

class MotionGeometry {
 public:
  std::vector<std::vector<MotionPart>> bodies;  // indexed like Scene::bodies
};

namespace {

// Half extents of the shape's own box, in its frame.
Eigen::Vector3d HalfExtents(const PrimitiveShape& shape, Eigen::Vector3d* center) {
  *center = Eigen::Vector3d::Zero();
  if (const auto* box = std::get_if<BoxShape>(&shape)) return 0.5 * box->size;
  if (const auto* sphere = std::get_if<SphereShape>(&shape)) {
    return Eigen::Vector3d::Constant(sphere->radius);
  }
  if (const auto* cyl = std::get_if<CylinderShape>(&shape)) {
    return Eigen::Vector3d(cyl->radius, cyl->radius, 0.5 * cyl->length);
  }
  const auto& mesh = std::get<MeshShape>(shape);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = -lo;
  for (const Eigen::Vector3d& v : mesh.mesh->vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  *center = 0.5 * (lo + hi);
  return 0.5 * (hi - lo);
}

// The exact world box of a shape posed at X_WP.
void GrowExact(const PrimitiveShape& shape, const Pose& X_WP, WorldBox* box) {
  const Eigen::Matrix3d R = X_WP.q.normalized().toRotationMatrix();
  Eigen::Vector3d e;
  if (const auto* b = std::get_if<BoxShape>(&shape)) {
    e = 0.5 * (R.cwiseAbs() * b->size);
  } else if (const auto* s = std::get_if<SphereShape>(&shape)) {
    e = Eigen::Vector3d::Constant(s->radius);
  } else if (const auto* c = std::get_if<CylinderShape>(&shape)) {
    const Eigen::Vector3d a = R.col(2);
    for (int k = 0; k < 3; ++k) {
      e[k] = 0.5 * c->length * std::abs(a[k]) +
             c->radius * std::sqrt(std::max(0.0, 1.0 - a[k] * a[k]));
    }
  } else {
    for (const Eigen::Vector3d& v : std::get<MeshShape>(shape).mesh->vertices) {
      const Eigen::Vector3d w = X_WP * v;
      box->lo = box->lo.cwiseMin(w);
      box->hi = box->hi.cwiseMax(w);
    }
    return;
  }
  box->lo = box->lo.cwiseMin(X_WP.p - e);
  box->hi = box->hi.cwiseMax(X_WP.p + e);
}

// The exact lowest world z of a shape posed at X_WP.
double LowestZ(const PrimitiveShape& shape, const Pose& X_WP) {
  WorldBox box;
  GrowExact(shape, X_WP, &box);
  return box.lo.z();
}

bool BoxesOverlap(const WorldBox& a, const WorldBox& b, double margin) {
  return (a.lo.array() <= b.hi.array() + margin).all() &&
         (b.lo.array() <= a.hi.array() + margin).all();
}

// Broad-phase callbacks. Obstacles carry a pointer to their body id as user data; the mover's
// objects carry none.
struct CollideData {
  fcl::CollisionRequestd request;
  std::vector<int>* ids = nullptr;  // null: stop at the first hit
  bool hit = false;
};

int OtherId(fcl::CollisionObjectd* o1, fcl::CollisionObjectd* o2) {
  void* data = o1->getUserData() != nullptr ? o1->getUserData() : o2->getUserData();
  return *static_cast<const int*>(data);
}

bool CollideCallback(fcl::CollisionObjectd* o1, fcl::CollisionObjectd* o2, void* raw) {
  auto* data = static_cast<CollideData*>(raw);
  const int id = OtherId(o1, o2);
  if (data->ids != nullptr &&
      std::find(data->ids->begin(), data->ids->end(), id) != data->ids->end()) {
    return false;
  }
  fcl::CollisionResultd result;
  if (fcl::collide(o1, o2, data->request, result) == 0) return false;
  data->hit = true;
  if (data->ids == nullptr) return true;  // stop
  data->ids->push_back(id);
  return false;
}

// Distances are approximate, as FCL allows: a bounding-volume pair is pruned when it cannot
// beat the best distance so far by more than abs_err (and the factor 1 + rel_err), which makes
// mesh queries near contact several times cheaper. `min` is kept as a lower bound on the true
// distance: (d - abs_err) / (1 + rel_err).
struct DistanceData {
  double min = kInf;
  double rel_err = 0.0;
  double abs_err = 0.0;
};

bool DistanceCallback(fcl::CollisionObjectd* o1, fcl::CollisionObjectd* o2, void* raw,
                      double& dist) {
  auto* data = static_cast<DistanceData*>(raw);
  fcl::DistanceRequestd request(/*enable_nearest_points=*/false, /*enable_signed_distance=*/false,
                                data->rel_err, data->abs_err);
  fcl::DistanceResultd result;
  double d = fcl::distance(o1, o2, request, result);
  if (d > 0.0) d = std::max(0.0, (d - data->abs_err) / (1.0 + data->rel_err));
  data->min = std::min(data->min, d);
  dist = data->min;
  return data->min <= 0.0;
}

}  // namespace

Result<std::shared_ptr<const MotionGeometry>> BuildMotionGeometry(const Scene& scene) {
  auto out = std::make_shared<MotionGeometry>();
  out->bodies.resize(scene.bodies.size());
  try {
    for (size_t i = 0; i < scene.bodies.size(); ++i) {
      std::vector<std::pair<PrimitiveShape, Pose>> parts;
      if (const auto* compound = std::get_if<CompoundShape>(&scene.bodies[i].shape)) {
        for (const CompoundPart& part : compound->parts)
          parts.emplace_back(part.shape, part.X_BP);
      } else {
        std::visit(
            [&](const auto& s) {
              using S = std::decay_t<decltype(s)>;
              if constexpr (!std::is_same_v<S, CompoundShape>) parts.emplace_back(s, Pose{});
            },
            scene.bodies[i].shape);
      }
      for (auto& [shape, X_BP] : parts) {
        MotionPart part;
        part.geometry = MakeFclGeometry(shape);
        if (!part.geometry) {
          return FailField("/bodies/" + std::to_string(i) + "/shape", "shape has no geometry");
        }
        Eigen::Vector3d c;
        const Eigen::Vector3d h = HalfExtents(shape, &c);
        for (int k = 0; k < 8; ++k) {
          part.corners_P.push_back(c + Eigen::Vector3d((k & 1) ? h.x() : -h.x(),
                                                       (k & 2) ? h.y() : -h.y(),
                                                       (k & 4) ? h.z() : -h.z()));
        }
        part.shape = std::move(shape);
        part.X_BP = X_BP;
        out->bodies[i].push_back(std::move(part));
      }
      if (out->bodies[i].empty()) {
        return FailField("/bodies/" + std::to_string(i) + "/shape", "shape has no geometry");
      }
    }
  } catch (const std::exception& e) {
    return Fail(ErrorCode::kInternal, std::string("FCL failed: ") + e.what());
  }
  return std::shared_ptr<const MotionGeometry>(std::move(out));
}

struct CollisionWorld::Impl {
  std::shared_ptr<const MotionGeometry> geometry;
  int mover = 0;
  int mover_id = 0;
  Pose X_WB_start;
  const std::vector<MotionPart>* mover_parts = nullptr;
  std::vector<int> obstacle_ids;  // stable storage: user data points into it
  std::vector<std::unique_ptr<fcl::CollisionObjectd>> objects;
  std::vector<WorldBox> object_boxes;  // exact, parallel to objects
  mutable fcl::DynamicAABBTreeCollisionManagerd manager;
  WorldBox obstacles_box;
  WorldBox mover_start_box;
  double mover_radius = 0.0;
  double median_size = 0.0;
  bool ground = false;
  double ground_height = 0.0;

  // The mover's FCL objects at X_WB (fresh per call: queries may run on several threads).
  std::vector<fcl::CollisionObjectd> MoverObjects(const Pose& X_WB) const {
    std::vector<fcl::CollisionObjectd> out;
    out.reserve(mover_parts->size());
    for (const MotionPart& part : *mover_parts) {
      out.emplace_back(part.geometry, ToFcl(X_WB * part.X_BP));
      out.back().computeAABB();
    }
    return out;
  }

  // Lowest z of the mover at X_WB: corners first (cheap, conservative), exact when near.
  double LowestZ(const Pose& X_WB, double near) const {
    double rough = kInf;
    for (const MotionPart& part : *mover_parts) {
      const Pose X_WP = X_WB * part.X_BP;
      for (const Eigen::Vector3d& c : part.corners_P)
        rough = std::min(rough, (X_WP * c).z());
    }
    if (rough > ground_height + near) return rough;
    double exact = kInf;
    for (const MotionPart& part : *mover_parts)
      exact = std::min(exact, dismantle::LowestZ(part.shape, X_WB * part.X_BP));
    return exact;
  }
};

Result<CollisionWorld> CollisionWorld::Create(const Scene& scene,
                                              std::shared_ptr<const MotionGeometry> geometry,
                                              int mover, uint64_t obstacles) {
  const int n = static_cast<int>(scene.bodies.size());
  if (!geometry || static_cast<int>(geometry->bodies.size()) != n) {
    return Fail(ErrorCode::kInvalidArgument, "motion geometry does not match the scene");
  }
  if (mover < 0 || mover >= n) {
    return Fail(ErrorCode::kInvalidArgument, "no body with index " + std::to_string(mover));
  }
  auto impl = std::make_shared<Impl>();
  impl->geometry = std::move(geometry);
  impl->mover = mover;
  impl->mover_id = scene.bodies[mover].id;
  impl->X_WB_start = scene.bodies[mover].X_WB;
  impl->X_WB_start.q.normalize();
  impl->mover_parts = &impl->geometry->bodies[mover];
  impl->ground = scene.ground.enabled;
  impl->ground_height = scene.ground.height;

  std::vector<double> sizes;
  for (int i = 0; i < n; ++i) {
    WorldBox box;
    for (const MotionPart& part : impl->geometry->bodies[i])
      GrowExact(part.shape, scene.bodies[i].X_WB * part.X_BP, &box);
    sizes.push_back((box.hi - box.lo).maxCoeff());
    if (i == mover) impl->mover_start_box = box;
  }
  std::nth_element(sizes.begin(), sizes.begin() + sizes.size() / 2, sizes.end());
  impl->median_size = sizes[sizes.size() / 2];
  for (const MotionPart& part : *impl->mover_parts) {
    // Mesh vertices bound the radius more tightly than the mesh's box corners.
    double r = 0.0;
    if (const auto* mesh = std::get_if<MeshShape>(&part.shape)) {
      for (const Eigen::Vector3d& v : mesh->mesh->vertices)
        r = std::max(r, (part.X_BP * v).norm());
    } else {
      for (const Eigen::Vector3d& c : part.corners_P)
        r = std::max(r, (part.X_BP * c).norm());
    }
    impl->mover_radius = std::max(impl->mover_radius, r);
  }

  try {
    impl->obstacle_ids.reserve(n);
    for (int i = 0; i < n; ++i) {
      const bool present = i < 64 && ((obstacles >> i) & 1u);
      if (i == mover || !(present || scene.bodies[i].fixed)) continue;
      impl->obstacle_ids.push_back(scene.bodies[i].id);
    }
    size_t k = 0;
    for (int i = 0; i < n; ++i) {
      const bool present = i < 64 && ((obstacles >> i) & 1u);
      if (i == mover || !(present || scene.bodies[i].fixed)) continue;
      for (const MotionPart& part : impl->geometry->bodies[i]) {
        const Pose X_WP = scene.bodies[i].X_WB * part.X_BP;
        auto object = std::make_unique<fcl::CollisionObjectd>(part.geometry, ToFcl(X_WP));
        object->computeAABB();
        object->setUserData(&impl->obstacle_ids[k]);
        WorldBox box;
        GrowExact(part.shape, X_WP, &box);
        impl->obstacles_box.lo = impl->obstacles_box.lo.cwiseMin(box.lo);
        impl->obstacles_box.hi = impl->obstacles_box.hi.cwiseMax(box.hi);
        impl->object_boxes.push_back(box);
        impl->manager.registerObject(object.get());
        impl->objects.push_back(std::move(object));
      }
      ++k;
    }
    impl->manager.setup();
  } catch (const std::exception& e) {
    return Fail(ErrorCode::kInternal, std::string("FCL failed: ") + e.what());
  }
  return CollisionWorld(std::move(impl));
}

bool CollisionWorld::Collides(const Pose& X_WB, CollisionHits* hits) const {
  const Impl& w = *impl_;
  bool hit = false;
  if (hits != nullptr) *hits = CollisionHits{};
  if (w.ground && w.LowestZ(X_WB, 0.0) <= w.ground_height) {
    hit = true;
    if (hits == nullptr) return true;
    hits->ground = true;
  }
  std::vector<fcl::CollisionObjectd> mover = w.MoverObjects(X_WB);
  CollideData data;
  data.ids = hits != nullptr ? &hits->body_ids : nullptr;
  for (fcl::CollisionObjectd& part : mover) {
    w.manager.collide(&part, &data, CollideCallback);
    if (data.hit && hits == nullptr) return true;
  }
  if (hits != nullptr) std::sort(hits->body_ids.begin(), hits->body_ids.end());
  return hit || data.hit;
}

double CollisionWorld::Distance(const Pose& X_WB, double abs_err) const {
  const Impl& w = *impl_;
  double best = kInf;
  if (w.ground) best = w.LowestZ(X_WB, kInf) - w.ground_height;
  if (best <= 0.0) return best;
  std::vector<fcl::CollisionObjectd> mover = w.MoverObjects(X_WB);
  for (fcl::CollisionObjectd& part : mover) {
    DistanceData data;
    data.min = best;
    if (abs_err > 0.0) {
      data.rel_err = 0.5;
      data.abs_err = abs_err;
    }
    w.manager.distance(&part, &data, DistanceCallback);
    best = std::min(best, data.min);
    if (best <= 0.0) return best;
  }
  return best;
}

bool CollisionWorld::HasClearance(const Pose& X_WB, double clearance) const {
  const Impl& w = *impl_;
  if (w.ground && w.LowestZ(X_WB, clearance) - w.ground_height < clearance) return false;
  std::vector<fcl::CollisionObjectd> mover = w.MoverObjects(X_WB);
  for (fcl::CollisionObjectd& part : mover) {
    // Starting the search at the clearance prunes every obstacle whose box is farther.
    DistanceData data;
    data.min = clearance;
    data.rel_err = 0.25;
    data.abs_err = 0.1 * clearance;
    w.manager.distance(&part, &data, DistanceCallback);
    if (data.min < clearance) return false;
  }
  return true;
}

std::vector<StartContact> CollisionWorld::StartContacts(double tolerance) const {
  const Impl& w = *impl_;
  std::vector<StartContact> out;
  if (w.ground) {
    const double d = w.LowestZ(w.X_WB_start, kInf) - w.ground_height;
    if (d <= tolerance) {
      out.push_back(StartContact{-1, {Eigen::Vector3d(0, 0, -1)}, std::max(d, 0.0)});
    }
  }
  std::vector<fcl::CollisionObjectd> mover = w.MoverObjects(w.X_WB_start);
  WorldBox mover_box = w.mover_start_box;
  for (size_t k = 0; k < w.objects.size(); ++k) {
    if (!BoxesOverlap(mover_box, w.object_boxes[k], tolerance)) continue;
    const int id = *static_cast<const int*>(w.objects[k]->getUserData());
    StartContact contact{id, {}, kInf};
    for (fcl::CollisionObjectd& part : mover) {
      fcl::CollisionRequestd request(64, /*enable_contact=*/true);
      fcl::CollisionResultd result;
      if (fcl::collide(&part, w.objects[k].get(), request, result) > 0) {
        contact.distance = 0.0;
        for (size_t c = 0; c < result.numContacts(); ++c) {
          const Eigen::Vector3d n = result.getContact(c).normal;
          if (n.norm() > 1e-9) contact.n_W.push_back(n.normalized());
        }
        continue;
      }
      fcl::DistanceRequestd request_d(/*enable_nearest_points=*/true);
      fcl::DistanceResultd result_d;
      const double d = fcl::distance(&part, w.objects[k].get(), request_d, result_d);
      if (d <= tolerance) {
        contact.distance = std::min(contact.distance, std::max(d, 0.0));
        const Eigen::Vector3d n = result_d.nearest_points[1] - result_d.nearest_points[0];
        if (n.norm() > 1e-12) contact.n_W.push_back(n.normalized());
      }
    }
    if (contact.distance <= tolerance) {
      // Merge this body with an earlier entry of the same id (compound obstacles).
      auto same = std::find_if(out.begin(), out.end(), [&](const StartContact& c) {
        return c.body_id == id;
      });
      if (same == out.end()) {
        out.push_back(std::move(contact));
      } else {
        same->distance = std::min(same->distance, contact.distance);
        same->n_W.insert(same->n_W.end(), contact.n_W.begin(), contact.n_W.end());
      }
    }
  }
  return out;
}

WorldBox CollisionWorld::MoverBox(const Pose& X_WB) const {
  const Impl& w = *impl_;
  if (X_WB.q.coeffs().isApprox(w.X_WB_start.q.coeffs(), 1e-12)) {
    const Eigen::Vector3d shift = X_WB.p - w.X_WB_start.p;
    return WorldBox{w.mover_start_box.lo + shift, w.mover_start_box.hi + shift};
  }
  WorldBox box;
  for (const MotionPart& part : *w.mover_parts) {
    const Pose X_WP = X_WB * part.X_BP;
    for (const Eigen::Vector3d& c : part.corners_P) {
      const Eigen::Vector3d p = X_WP * c;
      box.lo = box.lo.cwiseMin(p);
      box.hi = box.hi.cwiseMax(p);
    }
  }
  return box;
}

bool CollisionWorld::IsClear(const Pose& X_WB, double margin) const {
  const WorldBox& rest = impl_->obstacles_box;
  if (rest.empty()) return true;
  return !BoxesOverlap(MoverBox(X_WB), rest, margin);
}

const Pose& CollisionWorld::X_WB_start() const {
  return impl_->X_WB_start;
}
const WorldBox& CollisionWorld::obstacles_box() const {
  return impl_->obstacles_box;
}
double CollisionWorld::mover_radius() const {
  return impl_->mover_radius;
}
double CollisionWorld::mover_size() const {
  return (impl_->mover_start_box.hi - impl_->mover_start_box.lo).maxCoeff();
}
double CollisionWorld::median_body_size() const {
  return impl_->median_size;
}
int CollisionWorld::mover_id() const {
  return impl_->mover_id;
}
bool CollisionWorld::ground_enabled() const {
  return impl_->ground;
}
double CollisionWorld::ground_height() const {
  return impl_->ground_height;
}

}  // namespace dismantle
