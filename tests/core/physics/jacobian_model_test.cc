// The free bodies' equations of motion as the Newton matrix model sees them: free fall, the
// check against a wrong ydot, and the structure of the columns of a resting contact.
#include "core/physics/jacobian_model.h"

#include <vector>

#include <gtest/gtest.h>

#include "tests/support/scene_families.h"

namespace dismantle {
namespace {

using Eigen::Vector3d;

class JacobianModelTest : public ::testing::Test {
 protected:
  // Two boxes: one on the ground, one on it (or both in the air, `lift` m up and 1 cm apart:
  // boxes that touch exactly have a contact stiffness towards each other).
  void Build(double lift) {
    const double gap = lift > 0.0 ? 0.01 : 0.0;
    scene_.bodies.push_back(testing::MakeBox(1, {0.1, 0.1, 0.1}, {0, 0, 0.05 + lift}));
    scene_.bodies.push_back(testing::MakeBox(2, {0.1, 0.1, 0.1}, {0, 0, 0.15 + lift + gap}));
    geometry_ = *BuildSceneGeometry(scene_);
    bodies_ = MakeBodyModels(scene_, *geometry_, 0b11, {});
    for (int b = 0; b < 2; ++b)
      columns_.push_back({7 * b, 7, 14 + 6 * b, 6});
    params_.reference_length = 0.1;
    live_ = std::make_unique<ContactModel>(params_);
    y_.assign(26, 0.0);
    for (int b = 0; b < 2; ++b) {
      y_[7 * b] = 1.0;  // identity quaternion
      const Vector3d p = bodies_[b].X_WB0.p;
      for (int k = 0; k < 3; ++k)
        y_[7 * b + 4 + k] = p[k];
    }
  }
  std::vector<double> FreeFall() const {
    std::vector<double> fy(26, 0.0);
    for (int b = 0; b < 2; ++b)
      fy[14 + 6 * b + 5] = scene_.gravity.z();
    return fy;
  }
  Scene scene_;
  std::shared_ptr<const SceneGeometry> geometry_;
  std::vector<BodyModel> bodies_;
  std::vector<BodyColumns> columns_;
  ContactParams params_;
  std::unique_ptr<ContactModel> live_;
  std::vector<double> y_;
};

TEST_F(JacobianModelTest, FreeFallIsGravityAndAWrongDerivativeIsRefused) {
  Build(1.0);
  JacobianModel model(bodies_, columns_, *live_, scene_.gravity, {});
  model.SetSettling(false);
  std::vector<double> fy = FreeFall();
  EXPECT_TRUE(model.SetBase(y_.data(), fy.data()));
  fy[14 + 5] += 0.1;  // 1 % of gravity off
  EXPECT_FALSE(model.SetBase(y_.data(), fy.data()));
}

TEST_F(JacobianModelTest, FreeFallColumnsAreTheKinematics) {
  Build(1.0);
  JacobianModel model(bodies_, columns_, *live_, scene_.gravity, {});
  model.SetSettling(false);
  const std::vector<double> fy = FreeFall();
  ASSERT_TRUE(model.SetBase(y_.data(), fy.data()));
  const NewtonLayout layout = NewtonLayout::Dense(26);
  std::vector<double> data(26 * 26, 0.0);
  std::vector<double*> cols(26);
  for (int j = 0; j < 26; ++j)
    cols[j] = data.data() + 26 * j;
  NewtonMatrix matrix(layout, cols.data(), 26, 0);
  std::vector<double> inc(26, 1e-7);
  const std::vector<double> y_before = y_;
  model.Fill(y_.data(), inc, &matrix, Watchdog(CancelToken(), 10.0));
  EXPECT_EQ(y_, y_before);  // every move is undone
  for (int b = 0; b < 2; ++b) {
    const BodyColumns& c = columns_[b];
    // d(position rate)/d(velocity) = 1; d(quaternion rate)/d(angular velocity) = q / 2.
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(matrix.Get(c.q + 4 + k, c.u + 3 + k), 1.0, 1e-6);
      EXPECT_NEAR(matrix.Get(c.q + 1 + k, c.u + k), 0.5, 1e-6);
    }
    // No force depends on where a falling body is.
    for (int i = 0; i < 6; ++i) {
      for (int k = 0; k < 7; ++k)
        EXPECT_NEAR(matrix.Get(c.u + i, c.q + k), 0.0, 1e-6);
    }
  }
}

TEST_F(JacobianModelTest, AContactCouplesTheTwoBodies) {
  Build(0.0);
  // The lower box 10 um into the ground, the upper one 10 um into the lower one.
  y_[6] -= 1e-5;
  y_[13] -= 2e-5;
  JacobianModel model(bodies_, columns_, *live_, scene_.gravity, {});
  model.SetSettling(false);
  // The model's own derivative there, as Simbody would give it.
  ASSERT_FALSE(model.SetBase(y_.data(), FreeFall().data()));  // contacts push: not free fall
  const std::vector<double> fy = model.BaseDerivative(26);
  ASSERT_TRUE(model.SetBase(y_.data(), fy.data()));
  EXPECT_GT(fy[14 + 6 + 5], scene_.gravity.z());  // the upper box is pushed up
  const NewtonLayout layout = NewtonLayout::Dense(26);
  std::vector<double> data(26 * 26, 0.0);
  std::vector<double*> cols(26);
  for (int j = 0; j < 26; ++j)
    cols[j] = data.data() + 26 * j;
  NewtonMatrix matrix(layout, cols.data(), 26, 0);
  std::vector<double> inc(26, 1e-9);
  model.Fill(y_.data(), inc, &matrix, Watchdog(CancelToken(), 10.0));
  const int z_upper = 7 + 6, az_upper = 14 + 6 + 5, az_lower = 14 + 5;
  // Lowering the upper box pushes it up harder and the lower box down: a spring between them.
  EXPECT_LT(matrix.Get(az_upper, z_upper), 0.0);
  EXPECT_GT(matrix.Get(az_lower, z_upper), 0.0);
  EXPECT_NEAR(matrix.Get(az_lower, z_upper), -matrix.Get(az_upper, z_upper),
              1e-6 * std::abs(matrix.Get(az_upper, z_upper)));
}

}  // namespace
}  // namespace dismantle
