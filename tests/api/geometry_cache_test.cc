// Tests of GeometryCache: one build per scene and options however many plans ask, a new build
// for other options, eviction on delete and for room (entries and bytes), one build under
// concurrent requests, and the store below it: a restart reads the geometry back, and a bad or
// old blob is rebuilt, not trusted.

#include "api/geometry_cache.h"

#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "api/planning.h"
#include "core/geometry/geometry_codec.h"
#include "core/graph/task_runner.h"
#include "db/store.h"
#include "tests/db/temp_dir.h"
#include "tests/support/scene_families.h"

namespace dismantle::api {
namespace {

// Two stacked boxes: quick to build and to plan.
Scene TwoBoxes() {
  Scene scene;
  scene.bodies.push_back(testing::MakeBox(1, {0.1, 0.1, 0.1}, {0, 0, 0.05}));
  scene.bodies.push_back(testing::MakeBox(2, {0.1, 0.1, 0.1}, {0, 0, 0.15}));
  return scene;
}

// A builder that counts its calls (each is one decomposition of the scene).
struct CountingBuild {
  std::shared_ptr<std::atomic<int>> calls = std::make_shared<std::atomic<int>>(0);
  GeometryCache::BuildFn fn() const {
    auto counter = calls;
    return
        [counter](const Scene& scene, const GeometryOptions& options, const CancelToken& cancel) {
          ++*counter;
          return BuildSceneGeometry(scene, options, cancel);
        };
  }
};

// A second plan of the same scene gets the very geometry object of the first: built once.
TEST(GeometryCacheTest, SecondPlanReusesTheGeometry) {
  CountingBuild build;
  GeometryCache dut({}, nullptr, build.fn());
  const Scene scene = TwoBoxes();
  PlanRequest request;
  SerialRunner runner;
  std::vector<const SceneGeometry*> seen;
  for (int plan = 0; plan < 2; ++plan) {
    auto geometry = dut.Get("scene-a", scene, PlanGeometryOptions(request));
    ASSERT_TRUE(geometry.has_value());
    seen.push_back(geometry->get());
    auto result = RunPlan(scene, *geometry, {}, request, runner);
    ASSERT_TRUE(result.has_value()) << result.error().ToString();
  }
  EXPECT_EQ(seen[0], seen[1]);
  EXPECT_EQ(build.calls->load(), 1);
  EXPECT_EQ(dut.stats().builds, 1);
  EXPECT_EQ(dut.stats().hits, 1);
}

// Other geometry options (cylinder_sides) are another entry, built anew; the first stays.
TEST(GeometryCacheTest, OtherOptionsBuildAnew) {
  CountingBuild build;
  GeometryCache dut({}, nullptr, build.fn());
  const Scene scene = TwoBoxes();
  GeometryOptions sixteen;
  GeometryOptions twenty_four;
  twenty_four.cylinder_sides = 24;
  auto a = dut.Get("scene-a", scene, sixteen);
  auto b = dut.Get("scene-a", scene, twenty_four);
  auto c = dut.Get("scene-a", scene, sixteen);
  ASSERT_TRUE(a && b && c);
  EXPECT_NE(a->get(), b->get());
  EXPECT_EQ(a->get(), c->get());
  EXPECT_EQ(build.calls->load(), 2);
  EXPECT_EQ(dut.stats().entries, 2u);
}

// Deleting a scene drops all its entries (and only its): the next request builds again.
TEST(GeometryCacheTest, EvictDropsTheScene) {
  CountingBuild build;
  GeometryCache dut({}, nullptr, build.fn());
  const Scene scene = TwoBoxes();
  GeometryOptions other;
  other.cylinder_sides = 24;
  ASSERT_TRUE(dut.Get("scene-a", scene, {}));
  ASSERT_TRUE(dut.Get("scene-a", scene, other));
  ASSERT_TRUE(dut.Get("scene-b", scene, {}));
  dut.Evict("scene-a");
  EXPECT_EQ(dut.stats().entries, 1u);
  EXPECT_GT(dut.stats().bytes, 0u);
  ASSERT_TRUE(dut.Get("scene-b", scene, {}));
  EXPECT_EQ(build.calls->load(), 3);
  ASSERT_TRUE(dut.Get("scene-a", scene, {}));
  EXPECT_EQ(build.calls->load(), 4);
}

// With room for two entries, a third evicts the least recently used one.
TEST(GeometryCacheTest, LruEntryBoundHolds) {
  CountingBuild build;
  GeometryCacheLimits limits;
  limits.max_entries = 2;
  GeometryCache dut(limits, nullptr, build.fn());
  const Scene scene = TwoBoxes();
  ASSERT_TRUE(dut.Get("a", scene, {}));
  ASSERT_TRUE(dut.Get("b", scene, {}));
  ASSERT_TRUE(dut.Get("a", scene, {}));  // a is now the most recent
  ASSERT_TRUE(dut.Get("c", scene, {}));  // evicts b
  EXPECT_EQ(dut.stats().entries, 2u);
  EXPECT_EQ(dut.stats().evictions, 1);
  EXPECT_EQ(build.calls->load(), 3);
  ASSERT_TRUE(dut.Get("a", scene, {}));
  EXPECT_EQ(build.calls->load(), 3);
  ASSERT_TRUE(dut.Get("b", scene, {}));
  EXPECT_EQ(build.calls->load(), 4);
  EXPECT_LE(dut.stats().entries, 2u);
}

// The byte budget holds: with room for one scene's geometry, the cache never keeps two, and a
// geometry larger than the whole budget is handed out but not kept.
TEST(GeometryCacheTest, LruByteBoundHolds) {
  const Scene scene = TwoBoxes();
  const size_t one = SceneGeometryBytes(**BuildSceneGeometry(scene));
  CountingBuild build;
  GeometryCacheLimits limits;
  limits.max_bytes = one + one / 2;
  GeometryCache dut(limits, nullptr, build.fn());
  for (const char* id : {"a", "b", "c"}) {
    ASSERT_TRUE(dut.Get(id, scene, {}));
    EXPECT_LE(dut.stats().bytes, limits.max_bytes);
    EXPECT_EQ(dut.stats().entries, 1u);
  }
  GeometryCacheLimits tiny;
  tiny.max_bytes = one / 2;
  GeometryCache small(tiny, nullptr, build.fn());
  auto geometry = small.Get("a", scene, {});
  ASSERT_TRUE(geometry.has_value());
  EXPECT_NE(*geometry, nullptr);
  EXPECT_EQ(small.stats().entries, 0u);
  EXPECT_EQ(small.stats().bytes, 0u);
}

// Plans starting together on one scene wait for one build instead of each decomposing.
TEST(GeometryCacheTest, ConcurrentRequestsBuildOnce) {
  CountingBuild build;
  GeometryCache dut({}, nullptr, build.fn());
  const Scene scene = TwoBoxes();
  std::vector<const SceneGeometry*> seen(8, nullptr);
  std::vector<std::thread> threads;
  for (size_t t = 0; t < seen.size(); ++t) {
    threads.emplace_back([&, t] {
      auto geometry = dut.Get("scene-a", scene, {});
      if (geometry) seen[t] = geometry->get();
    });
  }
  for (std::thread& t : threads)
    t.join();
  EXPECT_EQ(build.calls->load(), 1);
  for (const SceneGeometry* g : seen)
    EXPECT_EQ(g, seen[0]);
}

// A failed build is returned and not kept: the next request tries again.
TEST(GeometryCacheTest, FailedBuildIsNotKept) {
  auto calls = std::make_shared<int>(0);
  GeometryCache dut({}, nullptr,
                    [calls](const Scene&, const GeometryOptions&,
                            const CancelToken&) -> Result<std::shared_ptr<const SceneGeometry>> {
                      ++*calls;
                      return Fail(ErrorCode::kInvalidArgument, "no geometry");
                    });
  EXPECT_FALSE(dut.Get("a", TwoBoxes(), {}).has_value());
  EXPECT_FALSE(dut.Get("a", TwoBoxes(), {}).has_value());
  EXPECT_EQ(*calls, 2);
  EXPECT_EQ(dut.stats().entries, 0u);
}

class GeometryCacheStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto store = db::Store::Open(dir_.File("dismantle.db"));
    ASSERT_TRUE(store) << store.error().ToString();
    store_ = std::move(*store);
    db::SceneRecord record;
    record.id = "scene-a";
    record.name = "two boxes";
    record.bodies = 2;
    record.json = "{}";
    ASSERT_TRUE(store_->PutScene(record));
  }

  db::testing::TempDir dir_;
  std::unique_ptr<db::Store> store_;
  const Scene scene_ = TwoBoxes();
};

// A restarted server (a new cache over the same store) reads the geometry back, identical to
// the bit, without building.
TEST_F(GeometryCacheStoreTest, RestartReadsTheGeometryBack) {
  CountingBuild build;
  std::string first;
  {
    GeometryCache before({}, store_.get(), build.fn());
    auto geometry = before.Get("scene-a", scene_, {});
    ASSERT_TRUE(geometry.has_value());
    first = EncodeSceneGeometry(**geometry);
  }
  GeometryCache after({}, store_.get(), build.fn());
  auto geometry = after.Get("scene-a", scene_, {});
  ASSERT_TRUE(geometry.has_value());
  EXPECT_EQ(build.calls->load(), 1);
  EXPECT_EQ(after.stats().loads, 1);
  EXPECT_EQ(after.stats().builds, 0);
  EXPECT_EQ(EncodeSceneGeometry(**geometry), first);
}

// Garbage, a blob of another format and a blob of another scene's shape are rebuilt (and
// replaced in the store), never used.
TEST_F(GeometryCacheStoreTest, BadOrOldBlobIsRebuilt) {
  const std::string key = GeometryOptionsKey({});
  CountingBuild build;
  auto good = BuildSceneGeometry(scene_);
  ASSERT_TRUE(good.has_value());
  SceneGeometry three_bodies = **good;
  three_bodies.bodies.push_back(three_bodies.bodies[0]);
  const std::vector<db::StoredGeometry> bad = {
      {kSceneGeometryFormat, "not a geometry"},
      {static_cast<int64_t>(kSceneGeometryFormat) + 1, EncodeSceneGeometry(**good)},
      {kSceneGeometryFormat, EncodeSceneGeometry(**good).substr(0, 100)},
      {kSceneGeometryFormat, EncodeSceneGeometry(three_bodies)},
  };
  for (size_t i = 0; i < bad.size(); ++i) {
    ASSERT_TRUE(store_->PutSceneGeometry("scene-a", key, bad[i]));
    GeometryCache dut({}, store_.get(), build.fn());
    auto geometry = dut.Get("scene-a", scene_, {});
    ASSERT_TRUE(geometry.has_value());
    EXPECT_EQ((*geometry)->bodies.size(), 2u);
    EXPECT_EQ(dut.stats().rejected, 1) << "blob " << i;
    EXPECT_EQ(dut.stats().builds, 1) << "blob " << i;
    // The rebuilt geometry replaced the bad row.
    auto stored = store_->GetSceneGeometry("scene-a", key);
    ASSERT_TRUE(stored && *stored);
    EXPECT_EQ((*stored)->format, kSceneGeometryFormat);
    EXPECT_EQ((*stored)->data, EncodeSceneGeometry(**geometry));
  }
  EXPECT_EQ(build.calls->load(), static_cast<int>(bad.size()));
}

// Deleting the scene deletes its stored geometry; geometry of a scene that is gone is not
// stored.
TEST_F(GeometryCacheStoreTest, DeletedSceneTakesItsGeometry) {
  GeometryCache dut({}, store_.get());
  ASSERT_TRUE(dut.Get("scene-a", scene_, {}));
  const std::string key = GeometryOptionsKey({});
  ASSERT_TRUE(store_->GetSceneGeometry("scene-a", key).value().has_value());
  ASSERT_TRUE(store_->DeleteScene("scene-a"));
  dut.Evict("scene-a");
  EXPECT_FALSE(store_->GetSceneGeometry("scene-a", key).value().has_value());
  EXPECT_EQ(store_->PutSceneGeometry("scene-a", key, {kSceneGeometryFormat, "x"}).value(), false);
  EXPECT_EQ(dut.stats().entries, 0u);
}

}  // namespace
}  // namespace dismantle::api
