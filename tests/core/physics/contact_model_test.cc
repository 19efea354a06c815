// The contact force on its own (no Simbody): a resting face carries the weight it is pressed
// with, damping only resists approach, friction opposes sliding, and fixed bodies get nothing.
#include "core/physics/contact_model.h"

#include <vector>

#include <gtest/gtest.h>

#include "tests/support/scene_families.h"

namespace dismantle {
namespace {

using Eigen::Vector3d;

struct Forces {
  std::vector<Vector3d> force, torque;
};

class ContactModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    scene_.bodies.push_back(testing::MakeBox(1, {0.1, 0.1, 0.1}, {0, 0, 0.05}));
    scene_.bodies.push_back(testing::MakeBox(2, {0.1, 0.1, 0.1}, {0, 0, 0.15}));
    geometry_ = *BuildSceneGeometry(scene_);
    bodies_ = MakeBodyModels(scene_, *geometry_, 0b11, {});
    poses_ = GivenPoses(bodies_);
    params_.reference_length = 0.1;
    params_.edge_slop = 1e-4;
  }
  Forces Apply(ContactModel& model, size_t i, size_t j) {
    Forces out{std::vector<Vector3d>(bodies_.size(), Vector3d::Zero()),
               std::vector<Vector3d>(bodies_.size(), Vector3d::Zero())};
    const auto& points = model.Points(bodies_, poses_, i, j);
    model.Apply(bodies_, poses_, i, j, points,
                [&out](size_t k, const Vector3d& torque, const Vector3d& force) {
                  out.torque[k] += torque;
                  out.force[k] += force;
                });
    return out;
  }
  void Sink(size_t k, double depth) {
    MoveBody(bodies_[k], poses_[k].R, poses_[k].p - Vector3d(0, 0, depth), &poses_[k]);
  }
  Scene scene_;
  std::shared_ptr<const SceneGeometry> geometry_;
  std::vector<BodyModel> bodies_;
  std::vector<BodyPose> poses_;
  ContactParams params_;
};

TEST_F(ContactModelTest, TouchingWithoutOverlapPushesNothing) {
  ContactModel model(params_);
  const Forces f = Apply(model, 0, 1);
  // Exactly touching up to rounding (0.15 - 0.05 is 1e-17 short of 0.1): nano-newtons at most
  // against a weight of 5 N.
  EXPECT_TRUE(f.force[0].isZero(1e-9)) << f.force[0].transpose();
  EXPECT_TRUE(f.force[1].isZero(1e-9)) << f.force[1].transpose();
}

TEST_F(ContactModelTest, OverlapPushesApartEquallyAndOppositely) {
  ContactModel model(params_);
  Sink(1, 1e-5);  // the upper box 10 um into the lower one
  const Forces f = Apply(model, 0, 1);
  EXPECT_GT(f.force[1].z(), 0.0);
  EXPECT_NEAR(f.force[0].z(), -f.force[1].z(), 1e-9);
  EXPECT_NEAR(f.force[1].x(), 0.0, 1e-9);
  // A centred face: no torque about the mass centre, so the torque about the origin (the
  // centre) vanishes.
  EXPECT_TRUE(f.torque[1].isZero(1e-9)) << f.torque[1].transpose();
  // Proportional to the depth (a linear spring at rest).
  Sink(1, 1e-5);
  const Forces deeper = Apply(model, 0, 1);
  EXPECT_NEAR(deeper.force[1].z(), 2.0 * f.force[1].z(), 1e-6 * f.force[1].z());
}

TEST_F(ContactModelTest, DampingResistsApproachAndFrictionOpposesSliding) {
  ContactModel model(params_);
  Sink(1, 1e-5);
  const double rest = Apply(model, 0, 1).force[1].z();
  poses_[1].v = Vector3d(0, 0, -1e-3);  // approaching
  EXPECT_GT(Apply(model, 0, 1).force[1].z(), rest);
  poses_[1].v = Vector3d(0, 0, 1e-3);  // separating
  EXPECT_LT(Apply(model, 0, 1).force[1].z(), rest);
  poses_[1].v = Vector3d(0.1, 0, 0);  // sliding along +x, far above the transition speed
  const Forces sliding = Apply(model, 0, 1);
  const double mu = std::sqrt(bodies_[0].friction * bodies_[1].friction);
  EXPECT_NEAR(sliding.force[1].x(), -mu * sliding.force[1].z(), 1e-3 * rest);
}

TEST_F(ContactModelTest, GroundPairsAndFixedBodies) {
  ContactModel model(params_);
  Sink(0, 1e-5);
  const Forces ground = Apply(model, 0, 0);
  EXPECT_GT(ground.force[0].z(), 0.0);
  bodies_[0].fixed = true;
  EXPECT_TRUE(Apply(model, 0, 0).force[0].isZero(0.0));
}

TEST_F(ContactModelTest, CachedPointsAreThoseComputedAfresh) {
  ContactModel model(params_);
  Sink(1, 2e-5);
  const std::vector<ContactPoint> cached = model.Points(bodies_, poses_, 0, 1);
  std::vector<ContactPoint> fresh;
  model.ComputePoints(bodies_, poses_, 0, 1, &fresh);
  ASSERT_EQ(cached.size(), fresh.size());
  ASSERT_FALSE(cached.empty());
  for (size_t k = 0; k < cached.size(); ++k) {
    EXPECT_EQ(cached[k].point, fresh[k].point);
    EXPECT_EQ(cached[k].depth, fresh[k].depth);
  }
}

}  // namespace
}  // namespace dismantle
