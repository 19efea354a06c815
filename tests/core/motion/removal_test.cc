#include "core/motion/removal.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/graph/task_runner.h"
#include "core/motion/collision_world.h"
#include "tests/core/motion/motion_scenes.h"
#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

using ::testing::Contains;
using testing::kMoverId;

uint64_t AllBodies(const Scene& scene) {
  return (uint64_t{1} << scene.bodies.size()) - 1;
}

CollisionWorld WorldOf(const Scene& scene, int mover_id) {
  auto geometry = BuildMotionGeometry(scene);
  EXPECT_TRUE(geometry.has_value());
  const int mover = scene.IndexOf(mover_id);
  auto world = CollisionWorld::Create(scene, *geometry, mover, AllBodies(scene));
  EXPECT_TRUE(world.has_value()) << world.error().ToString();
  return *world;
}

// An independent re-check of a returned path: no point of the body moves more than `step`
// between two checked poses; the first `skip` of travel may touch the start contacts.
bool FineCheck(const CollisionWorld& world, const RemovalResult& r, double step, double skip) {
  const double radius = world.mover_radius();
  double travelled = 0.0;
  for (size_t i = 0; i + 1 < r.path.size(); ++i) {
    const Pose& a = r.path[i].X_WB;
    const Pose& b = r.path[i + 1].X_WB;
    const double d = (b.p - a.p).norm() + radius * a.q.angularDistance(b.q);
    const int n = std::max(1, static_cast<int>(std::ceil(d / step)));
    for (int j = 1; j <= n; ++j) {
      const double u = static_cast<double>(j) / n;
      if (travelled + u * d < skip) continue;
      const Pose X{a.p + u * (b.p - a.p), a.q.slerp(u, b.q).normalized()};
      if (world.Collides(X)) return false;
    }
    travelled += d;
  }
  return true;
}

// A returned path ends clear of the rest and starts at the body's start pose.
void ExpectEndsClear(const CollisionWorld& world, const RemovalResult& r, double margin) {
  ASSERT_GE(r.path.size(), 2u);
  EXPECT_TRUE(r.path.front().X_WB.p.isApprox(world.X_WB_start().p));
  EXPECT_TRUE(world.IsClear(r.path.back().X_WB, margin));
  for (size_t i = 1; i < r.path.size(); ++i)
    EXPECT_GE(r.path[i].t, r.path[i - 1].t);
}

// The box in a cage with a side window: every straight line is blocked and the RRT escapes.
TEST(RemovalTest, CageWithWindowNeedsTheRrt) {
  const Scene scene = testing::CageScene(/*window=*/true);
  const CollisionWorld world = WorldOf(scene, kMoverId);
  SerialRunner runner;
  RemovalOptions options;
  options.seed = 3;
  auto dut = PlanRemoval(world, options, runner);
  ASSERT_TRUE(dut.has_value()) << dut.error().ToString();
  ASSERT_TRUE(dut->found) << dut->reason;
  EXPECT_EQ(dut->method, RemovalMethod::kRrt);
  EXPECT_GT(dut->directions_tried, 6);
  for (const BlockedDirection& b : dut->blocked_directions)
    EXPECT_TRUE(b.skipped || !b.blocked_by.empty() || b.ground);
  const RemovalOptions resolved = ResolveOptions(world, options);
  ExpectEndsClear(world, *dut, resolved.clearance_margin);
  EXPECT_TRUE(FineCheck(world, *dut, 0.1 * resolved.rrt_resolution, resolved.contact_tolerance));
  // It leaves through the window (+x), not through a wall.
  EXPECT_GT(dut->path.back().X_WB.p.x(), 0.7);
}

// The peg in a tight hole comes out along exactly +z; a 1 degree tilt and every hemisphere
// sample are blocked by the hole's walls.
TEST(RemovalTest, PegOnlyAlongTheExactAxis) {
  const Scene scene = testing::PegScene();
  const CollisionWorld world = WorldOf(scene, kMoverId);
  SerialRunner runner;
  RemovalOptions options;
  auto dut = PlanRemoval(world, options, runner);
  ASSERT_TRUE(dut.has_value());
  ASSERT_TRUE(dut->found);
  EXPECT_EQ(dut->method, RemovalMethod::kStraight);
  EXPECT_TRUE(dut->direction.isApprox(Eigen::Vector3d(0, 0, 1)));
  EXPECT_EQ(dut->directions_tried, 1);

  const RemovalOptions resolved = ResolveOptions(world, options);
  const double tilt = M_PI / 180.0;
  const LineCheck tilted =
      CheckStraightLine(world, Eigen::Vector3d(std::sin(tilt), 0, std::cos(tilt)), resolved);
  EXPECT_FALSE(tilted.free);
  EXPECT_THAT(tilted.blocked.blocked_by, Contains(2));

  RemovalOptions samples_only = options;
  samples_only.canonical_axes = false;
  samples_only.contact_directions = false;
  samples_only.rrt = false;
  auto blocked = PlanRemoval(world, samples_only, runner);
  ASSERT_TRUE(blocked.has_value());
  EXPECT_FALSE(blocked->found);
  EXPECT_FALSE(blocked->blocked_by.empty());
}

// A box in a closed cage has no removal: found false, with the walls that blocked it.
TEST(RemovalTest, EnclosedBodyIsNotRemovable) {
  const Scene scene = testing::CageScene(/*window=*/false);
  const CollisionWorld world = WorldOf(scene, kMoverId);
  SerialRunner runner;
  RemovalOptions options;
  options.rrt_max_samples = 3000;
  auto dut = PlanRemoval(world, options, runner);
  ASSERT_TRUE(dut.has_value());
  EXPECT_FALSE(dut->found);
  EXPECT_FALSE(dut->reason.empty());
  EXPECT_THAT(dut->blocked_by, Contains(2));  // the roof blocks +z
  EXPECT_THAT(dut->blocked_by, Contains(6));  // the +x wall blocks +x
  EXPECT_GT(dut->rrt_samples, 0);
}

// The same seed gives the same RRT path, pose by pose, and the same sample count.
TEST(RemovalTest, SameSeedSameResult) {
  const Scene scene = testing::CageScene(/*window=*/true);
  const CollisionWorld world = WorldOf(scene, kMoverId);
  SerialRunner serial;
  RemovalOptions options;
  options.seed = 11;
  auto a = PlanRemoval(world, options, serial);
  auto b = PlanRemoval(world, options, serial);
  ASSERT_TRUE(a.has_value() && b.has_value());
  ASSERT_TRUE(a->found);
  ASSERT_EQ(a->path.size(), b->path.size());
  for (size_t i = 0; i < a->path.size(); ++i) {
    EXPECT_EQ(a->path[i].t, b->path[i].t);
    EXPECT_EQ(a->path[i].X_WB.p, b->path[i].X_WB.p);
    EXPECT_EQ(a->path[i].X_WB.q.coeffs(), b->path[i].X_WB.q.coeffs());
  }
  EXPECT_EQ(a->rrt_samples, b->rrt_samples);
}

// A runner on 4 real threads, so that the directions are traced concurrently (the tests above
// run serially; this one is the case ThreadSanitizer builds check).
class FourThreads final : public TaskRunner {
 public:
  void ParallelFor(size_t count, const std::function<void(size_t)>& fn) override {
    std::atomic<size_t> next{0};
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t) {
      threads.emplace_back([&] {
        for (size_t i = next++; i < count; i = next++)
          fn(i);
      });
    }
    for (std::thread& t : threads)
      t.join();
  }
  int concurrency() const override { return 4; }
};

// Directions traced on 4 threads give the serial answer: the same blocked lines on the cage
// and the same escape path for the same seed.
TEST(RemovalTest, ParallelDirectionsMatchSerial) {
  const Scene scene = testing::CageScene(/*window=*/true);
  const CollisionWorld world = WorldOf(scene, kMoverId);
  SerialRunner serial;
  FourThreads parallel;
  RemovalOptions options;
  options.seed = 5;
  auto a = PlanRemoval(world, options, serial);
  auto b = PlanRemoval(world, options, parallel);
  ASSERT_TRUE(a.has_value() && b.has_value());
  EXPECT_EQ(a->found, b->found);
  EXPECT_EQ(a->directions_tried, b->directions_tried);
  ASSERT_EQ(a->blocked_directions.size(), b->blocked_directions.size());
  for (size_t i = 0; i < a->blocked_directions.size(); ++i) {
    EXPECT_EQ(a->blocked_directions[i].blocked_by, b->blocked_directions[i].blocked_by);
    EXPECT_EQ(a->blocked_directions[i].skipped, b->blocked_directions[i].skipped);
  }
  ASSERT_EQ(a->path.size(), b->path.size());
  for (size_t i = 0; i < a->path.size(); ++i)
    EXPECT_EQ(a->path[i].X_WB.p, b->path[i].X_WB.p);
  const Scene peg = testing::PegScene();
  auto p = PlanRemoval(WorldOf(peg, kMoverId), RemovalOptions{}, parallel);
  ASSERT_TRUE(p.has_value());
  EXPECT_TRUE(p->found);
  EXPECT_EQ(p->direction, Eigen::Vector3d(0, 0, 1));
}

// Sequence input is checked: unknown, fixed and repeated ids are invalid arguments.
TEST(RemovalTest, SequenceRejectsBadIds) {
  const Scene scene = testing::PegScene();
  SerialRunner runner;
  for (const std::vector<int>& ids : {std::vector<int>{}, std::vector<int>{42}, std::vector<int>{1},
                                      std::vector<int>{kMoverId, kMoverId}}) {
    auto dut = PlanRemovalSequence(scene, nullptr, ids, {}, runner);
    ASSERT_FALSE(dut.has_value());
    EXPECT_EQ(dut.error().code, ErrorCode::kInvalidArgument);
  }
}

}  // namespace
}  // namespace dismantle
