// The goals answered without the whole graph, on structures too large for it: removable on an
// 18-level Jenga tower, a sequence of a 6-row wall of 33 bricks, of a 20-level Jenga tower (60
// blocks) and of the ASAP beam (without and with a motion for every removal), and the fewest
// removals that free a bottom brick of the wall.
// One row per question: bodies, answer, checks and wall time, with the goal.
//   goals_bench [--threads N] [--only NAME]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/geometry/body_geometry.h"
#include "core/geometry/contact_graph.h"
#include "core/planning/goals.h"
#include "core/planning/plan.h"
#include "server/thread_pool.h"
#include "tests/support/scene_families.h"
#include "tests/support/scene_files.h"

namespace {

using dismantle::Scene;

struct Row {
  std::string name, goal;
  int bodies = 0;
  std::string answer;
  dismantle::PlanCounters counters;
  double geometry_s = 0.0;
  double goal_s = 0.0;
};

std::string Ids(const Scene& scene, const std::vector<int>& bodies) {
  std::string out;
  for (int b : bodies)
    out += (out.empty() ? "" : " ") + std::to_string(scene.bodies[b].id);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  int threads = 2;
  std::string only;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) {
      threads = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--only") && i + 1 < argc) {
      only = argv[++i];
    } else {
      std::fprintf(stderr, "usage: %s [--threads N] [--only NAME]\n", argv[0]);
      return 2;
    }
  }
  using dismantle::testing::BrickWall;
  using dismantle::testing::JengaLevel;
  using dismantle::testing::JengaTower;
  using dismantle::testing::WallRemoval;
  struct Question {
    std::string name;
    std::string goal;  // removable, sequence, free
    std::function<Scene()> scene;
    int target_index = -1;
    const char* budget;
    bool motions = false;  // sequence: every removal needs a motion (RunSequence)
  };
  const std::vector<Question> questions = {
      {"jenga 18 levels (54 blocks)", "removable",
       [] {
         return JengaTower(18, JengaLevel::kFull, true).scene;
       },
       -1, "10 s"},
      {"wall 6 rows (33 bricks)", "sequence",
       [] {
         return BrickWall(5, WallRemoval::kNone, 6).scene;
       },
       -1, "30 s"},
      {"wall 6 rows, bottom end brick", "free",
       [] {
         return BrickWall(5, WallRemoval::kNone, 6).scene;
       },
       0, "30 s"},
      {"wall 6 rows, bottom middle brick", "free",
       [] {
         return BrickWall(5, WallRemoval::kNone, 6).scene;
       },
       2, "30 s"},
      {"jenga 20 levels (60 blocks)", "sequence",
       [] {
         return JengaTower(20, JengaLevel::kFull, true).scene;
       },
       -1, "120 s"},
      {"ASAP beam (no motions)", "sequence",
       [] {
         return *dismantle::testing::LoadExample("asap_beam.json");
       },
       -1, "3 s"},
      {"ASAP beam (with motions)", "sequence",
       [] {
         return *dismantle::testing::LoadExample("asap_beam.json");
       },
       -1, "3 s", true},
  };
  dismantle::ThreadRunner runner(threads);
  std::printf(
      "| question | goal | bodies | answer | checks | stable | geometry s | goal s | "
      "goal |\n|---|---|---|---|---|---|---|---|---|\n");
  for (const Question& q : questions) {
    if (!only.empty() && q.name.find(only) == std::string::npos) continue;
    const Scene scene = q.scene();
    const auto t0 = std::chrono::steady_clock::now();
    auto geometry = dismantle::BuildSceneGeometry(scene);
    auto contacts = dismantle::BuildContactGraph(scene);
    if (!geometry || !contacts) {
      std::fprintf(stderr, "%s: geometry failed\n", q.name.c_str());
      return 1;
    }
    const auto t1 = std::chrono::steady_clock::now();
    dismantle::GoalInput input;
    input.scene = &scene;
    input.geometry = geometry->get();
    input.contact_graph = &*contacts;
    input.stability = dismantle::MakeStabilityFn(scene, *geometry, {});
    Row row;
    row.name = q.name;
    row.goal = q.goal;
    row.bodies = static_cast<int>(scene.bodies.size());
    if (q.goal == "removable") {
      auto r = dismantle::FindRemovable(input, 0, runner);
      if (!r) return 1;
      row.answer = std::to_string(r->removable.size()) + " of " +
                   std::to_string(r->verdicts.size()) + " removable";
      row.counters = r->counters;
    } else if (q.goal == "sequence" && q.motions) {
      dismantle::PlanRequest request;
      request.goal = dismantle::PlanGoal::kSequence;
      request.motions = true;
      auto r = dismantle::RunSequence(scene, *geometry, request, runner);
      if (!r) {
        std::fprintf(stderr, "%s: %s\n", q.name.c_str(), r.error().ToString().c_str());
        return 1;
      }
      row.answer = r->found ? "found: " + Ids(scene, r->sequence) : "none";
      for (const dismantle::RemovalResult& step : r->motions.steps) {
        char dir[64];
        std::snprintf(dir, sizeof(dir), " %d:%s(%.0f,%.0f,%.0f)", step.body,
                      dismantle::RemovalMethodName(step.method), step.direction.x(),
                      step.direction.y(), step.direction.z());
        row.answer += dir;
      }
      row.counters = r->counters;
    } else if (q.goal == "sequence") {
      auto r = dismantle::FindSequence(input, runner);
      if (!r) return 1;
      row.answer = r->found ? "found: " + Ids(scene, r->sequence) : "none";
      row.counters = r->counters;
    } else {
      auto r = dismantle::FindFewestRemovals(input, q.target_index, runner);
      if (!r) return 1;
      row.answer = r->found ? "body " + std::to_string(scene.bodies[q.target_index].id) +
                                  " after " + std::to_string(r->removals.size()) +
                                  " removals: " + Ids(scene, r->removals)
                            : "cannot be freed";
      row.counters = r->counters;
    }
    const auto t2 = std::chrono::steady_clock::now();
    row.geometry_s = std::chrono::duration<double>(t1 - t0).count();
    row.goal_s = std::chrono::duration<double>(t2 - t1).count();
    std::printf("| %s | %s | %d | %s%s | %lld | %lld | %.2f | %.2f | %s |\n", row.name.c_str(),
                row.goal.c_str(), row.bodies, row.answer.c_str(),
                row.counters.truncated
                    ? (" (truncated: " + row.counters.truncated_reason + ")").c_str()
                    : "",
                static_cast<long long>(row.counters.attempts),
                static_cast<long long>(row.counters.stable_configurations), row.geometry_s,
                row.goal_s, q.budget);
    std::fflush(stdout);
  }
  return 0;
}
