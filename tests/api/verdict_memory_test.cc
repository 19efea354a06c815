#include "api/verdict_memory.h"

#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "core/geometry/body_geometry.h"
#include "core/physics/stability.h"
#include "db/store.h"
#include "tests/db/temp_dir.h"
#include "tests/support/scene_files.h"

namespace dismantle::api {
namespace {

// A stored scene document as api/ makes it: one box on the ground.
std::string Scene(const std::string& id, const std::string& name, double x,
                  const std::string& demonstrations = "[]") {
  return R"({"id":")" + id + R"(","name":")" + name +
         R"(","version":1,"gravity":[0,0,-9.81],"ground":{"height":0,"friction":0.6},)"
         R"("bodies":[{"id":1,"name":"box","shape":{"type":"box","size":[0.1,0.1,0.1]},)"
         R"("pose":{"position":[)" +
         std::to_string(x) +
         R"(,0,0.05]},"density":600,"friction":0.6,"fixed":false}],)"
         R"("demonstrations":)" +
         demonstrations + "}";
}

// Names, ids and demonstrations do not decide a check: the same scene uploaded again (another
// id, another name) shares its verdicts.
TEST(CheckKeyTest, IgnoresNamesIdsAndDemonstrations) {
  const PlanRequest request;
  const auto a = CheckKey(Scene("a", "first", 0.0), request);
  const auto b = CheckKey(Scene("b", "second", 0.0, "[[1]]"), request);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(*a, *b);
  EXPECT_EQ(a->size(), 64u);
}

// The geometry and the stability and geometry options do.
TEST(CheckKeyTest, ChangesWithTheGeometryAndTheOptions) {
  const PlanRequest request;
  const std::string base = CheckKey(Scene("a", "n", 0.0), request).value();
  EXPECT_NE(CheckKey(Scene("a", "n", 0.01), request).value(), base);
  PlanRequest longer = request;
  longer.stability.simulated_time += 0.1;
  EXPECT_NE(CheckKey(Scene("a", "n", 0.0), longer).value(), base);
  PlanRequest sides = request;
  sides.stability.cylinder_sides = 24;
  EXPECT_NE(CheckKey(Scene("a", "n", 0.0), sides).value(), base);
  // The goal and the optimizations do not: they choose which checks, not their verdicts.
  PlanRequest other = request;
  other.goal = PlanGoal::kSequence;
  other.optimizations = Optimizations{false, false, false, false};
  EXPECT_EQ(CheckKey(Scene("a", "n", 0.0), other).value(), base);
  EXPECT_EQ(CheckKey("not json", request).error().code, ErrorCode::kInternal);
}

// The version in every check key names the verdicts the check gives: a change to the check
// that changes one of these verdicts must change the version too, or the verdicts remembered
// under the old keys would be reused by a check that now decides otherwise. When this fails
// after such a change: bump kCheckVersion (api/verdict_memory.cc) and set both values below.
// The verdicts: every configuration of the two 4-body examples, and the brick wall and
// experiment 1 whole and with each body taken away (a plan's first two levels), with the
// plans' default options. Stable and unstable ones, decided by statics and by simulation.
TEST(CheckKeyTest, TheVersionNamesTheVerdicts) {
  const PlanRequest request;
  std::string verdicts;
  for (const char* name : {"overhang.json", "tower.json", "brick_wall.json", "experiment1.json"}) {
    auto scene = testing::LoadExample(name);
    ASSERT_TRUE(scene) << scene.error().ToString();
    auto geometry = BuildSceneGeometry(*scene, PlanGeometryOptions(request));
    ASSERT_TRUE(geometry) << geometry.error().ToString();
    const uint64_t all = scene->MovableMask();
    std::vector<uint64_t> masks;
    if (scene->bodies.size() <= 5) {
      for (uint64_t m = all; m != 0; m = (m - 1) & all)
        masks.push_back(m);
    } else {
      masks.push_back(all);
      for (uint64_t rest = all; rest != 0; rest &= rest - 1)
        masks.push_back(all & ~(rest & -rest));
    }
    verdicts += name;
    for (uint64_t m : masks) {
      auto report = CheckStability(*scene, **geometry, m, request.stability);
      ASSERT_TRUE(report) << name << " " << m << ": " << report.error().ToString();
      verdicts += " " + std::to_string(m) + ":" +
                  std::to_string(static_cast<int>(report->verdict)) +
                  (report->decided_by_statics ? "+" : "");
    }
    verdicts += "\n";
  }
  EXPECT_EQ(CheckVersion(), "dismantle-check-1");
  EXPECT_EQ(db::Sha256Hex(verdicts),
            "5407b9ce6ff9ba6607054fd4bf3f32b887b173a26f8ab6c06aac686d81d7f260")
      << verdicts;
}

// Verdicts are recalled at once, written on Flush (undecided ones never), and a new Load of the
// same key sees them; another key does not.
TEST(StoredVerdictsTest, RememberFlushAndLoadAgain) {
  db::testing::TempDir dir;
  auto store = db::Store::Open(dir.File("d.db"));
  ASSERT_TRUE(store) << store.error().ToString();
  ASSERT_TRUE((*store)->PutScene(db::SceneRecord{"s1", "scene", 1, "{}", 0, {}}));
  EXPECT_EQ(StoredVerdicts::Load(**store, "nope", "k").error().code, ErrorCode::kNotFound);
  auto memory = StoredVerdicts::Load(**store, "s1", "k");
  ASSERT_TRUE(memory);
  EXPECT_FALSE((*memory)->Recall(3).has_value());
  (*memory)->Remember(3, CheckOutcome{Verdict::kStable, false});
  (*memory)->Remember(5, CheckOutcome{Verdict::kUnstable, true});
  (*memory)->Remember(7, CheckOutcome{Verdict::kUndecided, false});
  ASSERT_TRUE((*memory)->Recall(5).has_value());
  EXPECT_EQ((*memory)->Recall(5)->verdict, Verdict::kUnstable);
  EXPECT_TRUE((*memory)->Recall(5)->decided_by_statics);
  EXPECT_FALSE((*memory)->Recall(7).has_value());
  EXPECT_EQ((*store)->GetVerdicts("k")->size(), 0u);  // not written yet: batched
  ASSERT_TRUE((*memory)->Flush());
  EXPECT_EQ((*store)->GetVerdicts("k")->size(), 2u);
  auto again = StoredVerdicts::Load(**store, "s1", "k");
  ASSERT_TRUE(again);
  EXPECT_EQ((*again)->size(), 2u);
  EXPECT_EQ((*again)->Recall(3)->verdict, Verdict::kStable);
  auto other = StoredVerdicts::Load(**store, "s1", "other");
  EXPECT_EQ((*other)->size(), 0u);
}

}  // namespace
}  // namespace dismantle::api
