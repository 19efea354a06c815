// The verdict's bounds, one at a time, and the drive test that ends a settle early.
#include "core/physics/judge.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "core/geometry/body_geometry.h"
#include "core/physics/body_model.h"
#include "tests/support/scene_families.h"

namespace dismantle {
namespace {

class JudgeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    scene_.bodies.push_back(testing::MakeBox(1, {0.1, 0.1, 0.1}, {0, 0, 0.05}));
    scene_.bodies.push_back(testing::MakeBox(2, {0.1, 0.1, 0.1}, {0, 0, 0.15}));
    geometry_ = *BuildSceneGeometry(scene_);
    bodies_ = MakeBodyModels(scene_, *geometry_, 0b11, options_);
  }
  // Both bodies where they were given, at rest.
  std::vector<BodyMotion> AtRest() const {
    std::vector<BodyMotion> m(bodies_.size());
    for (size_t k = 0; k < bodies_.size(); ++k) {
      m[k].R = bodies_[k].X_WB0.q.toRotationMatrix();
      m[k].com = bodies_[k].X_WB0 * bodies_[k].p_BoBcm;
    }
    return m;
  }
  Scene scene_;
  std::shared_ptr<const SceneGeometry> geometry_;
  StabilityOptions options_;
  std::vector<BodyModel> bodies_;
};

TEST_F(JudgeTest, AtRestPassesEveryPhase) {
  Judge judge(bodies_, options_);
  EXPECT_FALSE(judge.Check(CheckPhase::kSettle, AtRest()));
  EXPECT_FALSE(judge.Check(CheckPhase::kRun, AtRest()));
  EXPECT_FALSE(judge.Check(CheckPhase::kEnd, AtRest()));
}

TEST_F(JudgeTest, TheWorstBoundNamesItsBody) {
  Judge judge(bodies_, options_);
  std::vector<BodyMotion> m = AtRest();
  m[0].com.x() += 0.6 * options_.drift_tolerance;  // within
  m[1].com.x() += 2.0 * options_.drift_tolerance;  // twice the bound
  auto v = judge.Check(CheckPhase::kRun, m);
  ASSERT_TRUE(v);
  EXPECT_EQ(v->body, 1u);
  EXPECT_NE(v->reason.find("drifted 10 mm horizontally"), std::string::npos) << v->reason;
}

TEST_F(JudgeTest, SpeedsCountOnlyAfterTheSettle) {
  Judge judge(bodies_, options_);
  std::vector<BodyMotion> m = AtRest();
  m[0].v_com = Eigen::Vector3d(2.0 * options_.lin_vel_threshold, 0, 0);
  EXPECT_FALSE(judge.Check(CheckPhase::kSettle, m));
  auto v = judge.Check(CheckPhase::kRun, m);
  ASSERT_TRUE(v);
  EXPECT_NE(v->reason.find("linear speed"), std::string::npos);
  EXPECT_DOUBLE_EQ(judge.max_linear_speed(), 2.0 * options_.lin_vel_threshold);
}

TEST_F(JudgeTest, RestIsRequiredAtTheEnd) {
  Judge judge(bodies_, options_);
  std::vector<BodyMotion> m = AtRest();
  m[1].w = Eigen::Vector3d(0, 0, 2.0 * options_.rest_ang_vel);  // below the run bound
  EXPECT_FALSE(judge.Check(CheckPhase::kRun, m));
  auto v = judge.Check(CheckPhase::kEnd, m);
  ASSERT_TRUE(v);
  EXPECT_NE(v->reason.find("not at rest"), std::string::npos);
}

TEST_F(JudgeTest, VerticalMotionAfterTheSettleIsFromWhereItEnded) {
  Judge judge(bodies_, options_);
  std::vector<BodyMotion> m = AtRest();
  const double sink = 1.5 * options_.vertical_tolerance;  // settled lower than given
  for (BodyMotion& b : m)
    b.com.z() -= sink;
  EXPECT_TRUE(judge.Check(CheckPhase::kRun, m));  // from the given pose: too far
  judge.StartRun({m[0].com.z(), m[1].com.z()});
  EXPECT_FALSE(judge.Check(CheckPhase::kRun, m));
}

TEST_F(JudgeTest, HeldRotationIsDrivenDecayingIsNot) {
  const double drive = options_.settle_drive_accel / options_.settle_angular_damping;
  {
    Judge judge(bodies_, options_);
    std::vector<BodyMotion> m = AtRest();
    m[1].w = Eigen::Vector3d(1.2 * drive, 0, 0);
    for (int k = 0; k < 2; ++k) {
      EXPECT_FALSE(judge.Check(CheckPhase::kSettle, m));
      EXPECT_FALSE(judge.driven());
    }
    EXPECT_FALSE(judge.Check(CheckPhase::kSettle, m));
    EXPECT_TRUE(judge.driven());
  }
  {
    Judge judge(bodies_, options_);
    std::vector<BodyMotion> m = AtRest();
    double w = 1.2 * drive;
    for (int k = 0; k < 5; ++k) {
      m[1].w = Eigen::Vector3d(w, 0, 0);
      judge.Check(CheckPhase::kSettle, m);
      EXPECT_FALSE(judge.driven());
      w *= 0.5 * Judge::kHeld;
    }
  }
}

}  // namespace
}  // namespace dismantle
