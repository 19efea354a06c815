#include "server/motion_cli.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#include "api/motion_json.h"
#include "api/scene_json.h"
#include "core/motion/collision_world.h"
#include "core/motion/removal.h"
#include "server/cli_common.h"
#include "server/thread_pool.h"

namespace dismantle {
namespace {

std::string IdList(const std::vector<int>& ids, bool ground) {
  std::string out;
  for (int id : ids)
    out += (out.empty() ? "" : ", ") + std::to_string(id);
  if (ground) out += out.empty() ? "the ground" : " and the ground";
  return out.empty() ? "nothing recorded" : out;
}

void PrintSummary(const Scene& scene, const MotionPlan& plan, size_t requested) {
  size_t removed = 0;
  for (const RemovalResult& s : plan.steps)
    removed += s.found ? 1 : 0;
  std::printf("%s: %zu of %zu bodies removed in %.2f s%s\n", scene.name.c_str(), removed, requested,
              plan.planning_time_s, plan.complete ? "" : " (stopped at a blocked body)");
  for (const RemovalResult& s : plan.steps) {
    if (!s.found) {
      std::printf("  body %d: no removal motion: %s\n    blocked by %s\n", s.body, s.reason.c_str(),
                  IdList(s.blocked_by, s.blocked_by_ground).c_str());
    } else if (s.method == RemovalMethod::kStraight) {
      std::printf(
          "  body %d: straight along (%.3f, %.3f, %.3f), %.4f m, %.2f s of motion, %d "
          "directions tried, %.0f ms\n",
          s.body, s.direction.x(), s.direction.y(), s.direction.z(), s.length, s.path.back().t,
          s.directions_tried, s.planning_time_s * 1e3);
    } else {
      std::printf(
          "  body %d: rrt path of %zu poses, %.4f m, %.2f s of motion, %lld samples, "
          "%.0f ms\n",
          s.body, s.path.size(), s.length, s.path.back().t, static_cast<long long>(s.rrt_samples),
          s.planning_time_s * 1e3);
    }
  }
}

}  // namespace

CLI::App* AddMotionSubcommand(CLI::App& app, MotionArgs* args) {
  CLI::App* motion = app.add_subcommand(
      "motion", "Non-destructive removal motions (straight lines, then a targetless RRT)");
  motion->add_option("scene", args->scene_file, "scene JSON file")->required();
  motion->add_option("--sequence", args->sequence, "body ids in removal order, e.g. 3,1,2")
      ->required();
  motion->add_option("--seed", args->seed, "random seed of the RRT (same seed, same result)");
  motion->add_flag("--json", args->json, "print {\"steps\": [...]}");
  motion->add_option("--threads", args->threads, "threads tracing directions (default: cores)")
      ->check(CLI::Range(0, 1024));
  motion->add_option("--time-limit", args->time_limit_s, "RRT wall-time budget per body, s")
      ->check(CLI::Range(0.0, 86400.0));
  return motion;
}

int RunMotionCommand(const MotionArgs& args) {
  auto scene = LoadScene(args.scene_file);
  if (!scene) return ReportError(scene.error());
  auto ids = ParseIdList(args.sequence, "--sequence");
  if (!ids) return ReportError(ids.error());
  RemovalOptions options;
  options.seed = args.seed;
  options.rrt_time_limit_s = args.time_limit_s;
  const int threads = args.threads > 0
                          ? args.threads
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  ThreadRunner runner(threads);
  auto plan = PlanRemovalSequence(*scene, nullptr, *ids, options, runner);
  if (!plan) {
    Error error = plan.error();
    for (FieldViolation& v : error.violations) {
      // "/sequence/i" names the i-th id of --sequence.
      if (v.pointer.rfind("/sequence", 0) == 0) v.pointer = "--sequence" + v.pointer.substr(9);
    }
    if (error.violations.size() == 1) {
      error.message = error.violations[0].pointer + ": " + error.violations[0].detail;
    }
    return ReportError(error);
  }
  if (args.json) {
    std::printf("%s\n", MotionPlanToJson(*plan, options.nominal_speed).c_str());
  } else {
    PrintSummary(*scene, *plan, ids->size());
  }
  return kExitOk;
}

}  // namespace dismantle
