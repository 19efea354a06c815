#include "core/planning/plan.h"

#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <utility>

#include "core/geometry/contact_graph.h"

namespace dismantle {

const char* PlanGoalName(PlanGoal goal) {
  switch (goal) {
    case PlanGoal::kGraph: return "graph";
    case PlanGoal::kSequence: return "sequence";
    case PlanGoal::kFree: return "free";
    case PlanGoal::kRemovable: return "removable";
  }
  return "graph";
}

Result<PlanGoal> ParsePlanGoal(const std::string& text, const std::string& pointer) {
  for (PlanGoal goal :
       {PlanGoal::kGraph, PlanGoal::kSequence, PlanGoal::kFree, PlanGoal::kRemovable}) {
    if (text == PlanGoalName(goal)) return goal;
  }
  return FailField(pointer, "must be one of graph, sequence, free, removable");
}

GeometryOptions PlanGeometryOptions(const PlanRequest& request) {
  GeometryOptions options;
  options.cylinder_sides = request.stability.cylinder_sides;
  return options;
}

StabilityFn MakeStabilityFn(const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                            const StabilityOptions& options,
                            std::shared_ptr<std::atomic<int64_t>> decided_by_statics) {
  return [&scene, geometry = std::move(geometry), options,
          decided_by_statics = std::move(decided_by_statics)](
             uint64_t mask, const CancelToken& token) -> Result<Verdict> {
    auto report = CheckStability(scene, *geometry, mask, options, token);
    if (!report) return tl::unexpected(report.error());
    if (report->decided_by_statics && decided_by_statics) ++*decided_by_statics;
    return report->verdict;
  };
}

Result<PlanResult> RunPlan(const Scene& scene, const std::vector<std::vector<int>>& demonstrations,
                           const PlanRequest& request, TaskRunner& runner,
                           const ProgressFn& progress, const CancelToken& cancel) {
  auto geometry = BuildSceneGeometry(scene, PlanGeometryOptions(request));
  if (!geometry) return tl::unexpected(geometry.error());
  return RunPlan(scene, *geometry, demonstrations, request, runner, progress, cancel);
}

Result<PlanResult> RunPlan(const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                           const std::vector<std::vector<int>>& demonstrations,
                           const PlanRequest& request, TaskRunner& runner,
                           const ProgressFn& progress, const CancelToken& cancel) {
  if (!geometry || geometry->bodies.size() != scene.bodies.size()) {
    std::fprintf(stderr, "RunPlan: geometry does not belong to the scene\n");
    std::abort();
  }
  auto contacts = BuildContactGraph(scene);
  if (!contacts) return tl::unexpected(contacts.error());
  PlanInput input;
  input.root = scene.MovableMask();
  input.demonstrations = demonstrations;
  input.contact_graph = &*contacts;
  PlanOptions options;
  options.optimizations = request.optimizations;
  options.max_configurations = request.max_configurations;
  options.time_limit_s = request.time_limit_s;
  auto statics = std::make_shared<std::atomic<int64_t>>(0);
  const StabilityFn stability =
      MakeStabilityFn(scene, std::move(geometry), request.stability, statics);
  auto result = BuildDisassemblyGraph(input, stability, options, runner, progress, cancel);
  if (result) result->counters.decided_by_statics = statics->load();
  return result;
}

namespace {

// Runs `search` on a GoalInput wired like the graph's.
template <class Search>
auto WithGoalInput(const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                   const PlanRequest& request, Search&& search)
    -> decltype(search(std::declval<const GoalInput&>())) {
  auto contacts = BuildContactGraph(scene);
  if (!contacts) return tl::unexpected(contacts.error());
  GoalInput input;
  input.scene = &scene;
  input.geometry = geometry.get();
  input.contact_graph = &*contacts;
  auto statics = std::make_shared<std::atomic<int64_t>>(0);
  input.stability = MakeStabilityFn(scene, geometry, request.stability, statics);
  input.max_configurations = request.max_configurations;
  input.time_limit_s = request.time_limit_s;
  auto result = search(input);
  if (result) result->counters.decided_by_statics = statics->load();
  return result;
}

}  // namespace

Result<RemovableResult> RunRemovable(const Scene& scene,
                                     std::shared_ptr<const SceneGeometry> geometry,
                                     const PlanRequest& request, TaskRunner& runner,
                                     const ProgressFn& progress, const CancelToken& cancel) {
  return WithGoalInput(scene, std::move(geometry), request, [&](const GoalInput& input) {
    return FindRemovable(input, request.from, runner, progress, cancel);
  });
}

Result<SequenceResult> RunSequence(const Scene& scene,
                                   std::shared_ptr<const SceneGeometry> geometry,
                                   const PlanRequest& request, TaskRunner& runner,
                                   const ProgressFn& progress, const CancelToken& cancel) {
  return WithGoalInput(scene, std::move(geometry), request, [&](const GoalInput& input) {
    return FindSequence(input, runner, progress, cancel);
  });
}

Result<FreeResult> RunFree(const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                           const PlanRequest& request, TaskRunner& runner,
                           const ProgressFn& progress, const CancelToken& cancel) {
  return WithGoalInput(scene, std::move(geometry), request, [&](const GoalInput& input) {
    return FindFewestRemovals(input, request.target, runner, progress, cancel);
  });
}

}  // namespace dismantle
