// Removal-motion benchmark: straight-line and RRT times on the cage (side window), the peg in a
// tight hole and the ASAP beam's whole sequence, over several seeds. Prints a markdown table.
// Goals (issue 5): cage escape solved in 10 of 10 seeds with median <= 0.5 s; the beam's whole
// sequence in <= 2 s.
//
//   motion_bench [--seeds N] [--threads N]

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "core/motion/collision_world.h"
#include "core/motion/removal.h"
#include "server/thread_pool.h"
#include "tests/core/motion/motion_scenes.h"
#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

struct Row {
  std::string name;
  int solved = 0;
  int runs = 0;
  std::vector<double> times;  // of solved runs
  std::vector<double> line_times;
  std::string method;
  double max_time = 0.0;
};

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// Plans `ids` of `scene` for every seed; a run is solved when the whole sequence is.
Row Run(const std::string& name, const Scene& scene, const std::vector<int>& ids, int seeds,
        TaskRunner& runner, RemovalOptions options = {}, bool expect_success = true) {
  Row row;
  row.name = name;
  auto geometry = BuildMotionGeometry(scene);
  if (!geometry) {
    std::fprintf(stderr, "%s: %s\n", name.c_str(), geometry.error().ToString().c_str());
    return row;
  }
  for (int seed = 1; seed <= seeds; ++seed) {
    options.seed = static_cast<uint32_t>(seed);
    const auto t0 = std::chrono::steady_clock::now();
    auto plan = PlanRemovalSequence(scene, *geometry, ids, options, runner);
    const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++row.runs;
    row.max_time = std::max(row.max_time, t);
    if (!plan) {
      std::fprintf(stderr, "%s: %s\n", name.c_str(), plan.error().ToString().c_str());
      continue;
    }
    std::string methods;
    for (const RemovalResult& s : plan->steps) {
      const std::string m = s.found ? RemovalMethodName(s.method) : "none";
      methods += methods.empty() ? m : "+" + m;
    }
    row.method = methods;
    if (plan->complete) {
      ++row.solved;
      row.times.push_back(t);
    } else if (expect_success) {
      std::fprintf(stderr, "%s, seed %d: %s\n", name.c_str(), seed,
                   plan->steps.back().reason.c_str());
    }
  }
  return row;
}

int Main(int argc, char** argv) {
  int seeds = 10;
  int threads = 2;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--seeds") == 0) seeds = std::max(1, std::atoi(argv[i + 1]));
    if (std::strcmp(argv[i], "--threads") == 0) threads = std::max(1, std::atoi(argv[i + 1]));
  }
  ThreadRunner runner(threads);
  std::vector<Row> rows;
  rows.push_back(
      Run("cage, side window (RRT)", testing::CageScene(true), {testing::kMoverId}, seeds, runner));
  RemovalOptions lines_only;
  lines_only.rrt = false;
  rows.push_back(Run("cage, side window: straight lines only (all blocked)",
                     testing::CageScene(true), {testing::kMoverId}, 1, runner, lines_only, false));
  RemovalOptions small_budget;
  small_budget.rrt_max_samples = 3000;
  rows.push_back(Run("closed cage (no motion; RRT budget 3000 samples)", testing::CageScene(false),
                     {testing::kMoverId}, 1, runner, small_budget, false));
  rows.push_back(
      Run("peg in a tight hole (straight)", testing::PegScene(), {testing::kMoverId}, 3, runner));
  auto beam = testing::LoadExample("asap_beam.json");
  if (beam) {
    rows.push_back(
        Run("ASAP beam, sequence 0,1,2,3,6 (straight)", *beam, {0, 1, 2, 3, 6}, 3, runner));
  } else {
    std::fprintf(stderr, "asap_beam.json: %s\n", beam.error().ToString().c_str());
  }

  std::printf("| case | method | solved | median s | max s |\n|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    // For a case expected to fail, "solved" counts runs that found a motion (0 is right).
    std::printf("| %s | %s | %d/%d | %.3f | %.3f |\n", r.name.c_str(), r.method.c_str(), r.solved,
                r.runs, Median(r.times), r.max_time);
  }
  std::printf("\n%d threads tracing directions; seeds 1..%d for the cage.\n", threads, seeds);
  return 0;
}

}  // namespace
}  // namespace dismantle

int main(int argc, char** argv) {
  return dismantle::Main(argc, argv);
}
