// Removal motions on the real ASAP beam assembly (CAD meshes that overlap by 1e-4..1e-3 of a
// unit in the assembled pose): top beams 0 and 1, posts 2 and 3, base 6.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/graph/task_runner.h"
#include "core/motion/collision_world.h"
#include "core/motion/removal.h"
#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

using ::testing::Contains;

class AsapBeamMotionTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto scene = testing::LoadExample("asap_beam.json");
    ASSERT_TRUE(scene.has_value()) << scene.error().ToString();
    scene_ = new Scene(std::move(*scene));
    auto geometry = BuildMotionGeometry(*scene_);
    ASSERT_TRUE(geometry.has_value());
    geometry_ = new std::shared_ptr<const MotionGeometry>(*geometry);
  }
  static void TearDownTestSuite() {
    delete scene_;
    delete geometry_;
  }
  static Scene* scene_;
  static std::shared_ptr<const MotionGeometry>* geometry_;
};
Scene* AsapBeamMotionTest::scene_ = nullptr;
std::shared_ptr<const MotionGeometry>* AsapBeamMotionTest::geometry_ = nullptr;

// Beams first along exactly +z, then the posts, then the base: the whole sequence succeeds.
TEST_F(AsapBeamMotionTest, FullSequenceBeamsPostsBase) {
  SerialRunner runner;
  auto dut = PlanRemovalSequence(*scene_, *geometry_, {0, 1, 2, 3, 6}, {}, runner);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  ASSERT_EQ(dut->steps.size(), 5u);
  EXPECT_TRUE(dut->complete);
  for (const RemovalResult& step : dut->steps) {
    EXPECT_TRUE(step.found) << "body " << step.body << ": " << step.reason;
    EXPECT_EQ(step.method, RemovalMethod::kStraight) << "body " << step.body;
  }
  for (int beam : {0, 1}) {
    EXPECT_TRUE(dut->steps[beam].direction.isApprox(Eigen::Vector3d(0, 0, 1)))
        << dut->steps[beam].direction.transpose();
  }
}

// The top beams: +z works and every hemisphere sample is blocked (tight pins).
TEST_F(AsapBeamMotionTest, TopBeamOnlyAlongPlusZ) {
  const uint64_t all = (uint64_t{1} << scene_->bodies.size()) - 1;
  auto world = CollisionWorld::Create(*scene_, *geometry_, 0, all & ~uint64_t{1});
  ASSERT_TRUE(world.has_value());
  const RemovalOptions resolved = ResolveOptions(*world, {});
  EXPECT_TRUE(CheckStraightLine(*world, Eigen::Vector3d(0, 0, 1), resolved).free);
  RemovalOptions samples_only;
  samples_only.canonical_axes = false;
  samples_only.contact_directions = false;
  samples_only.rrt = false;
  samples_only.hemisphere_samples = 32;
  SerialRunner runner;
  auto blocked = PlanRemoval(*world, samples_only, runner);
  ASSERT_TRUE(blocked.has_value());
  EXPECT_FALSE(blocked->found);
  EXPECT_THAT(blocked->blocked_by, Contains(2));
}

// A post before the beams cannot come out: found false, blocked by the beam on top of it.
TEST_F(AsapBeamMotionTest, PostFirstIsBlockedByTheBeam) {
  RemovalOptions options;
  options.rrt_max_samples = 1000;
  SerialRunner runner;
  auto dut = PlanRemovalSequence(*scene_, *geometry_, {2, 0}, options, runner);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  ASSERT_EQ(dut->steps.size(), 1u);
  EXPECT_FALSE(dut->complete);
  EXPECT_FALSE(dut->steps[0].found);
  EXPECT_EQ(dut->steps[0].body, 2);
  EXPECT_THAT(dut->steps[0].blocked_by, Contains(0));
}

// The base only after everything above it.
TEST_F(AsapBeamMotionTest, BaseLast) {
  RemovalOptions options;
  options.rrt_max_samples = 1000;
  SerialRunner runner;
  auto early = PlanRemovalSequence(*scene_, *geometry_, {6}, options, runner);
  ASSERT_TRUE(early.has_value());
  EXPECT_FALSE(early->steps[0].found);
  EXPECT_THAT(early->steps[0].blocked_by, Contains(2));
}

}  // namespace
}  // namespace dismantle
