#include "core/planning/plan.h"

#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <mutex>
#include <utility>

#include "core/geometry/contact_graph.h"
#include "core/motion/collision_world.h"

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

bool ChecksEveryChildOfStable(const PlanRequest& request) {
  const Optimizations& opt = request.optimizations;
  return request.goal == PlanGoal::kGraph && !opt.a && !opt.b && !opt.c;
}

GeometryOptions PlanGeometryOptions(const PlanRequest& request) {
  GeometryOptions options;
  options.cylinder_sides = request.stability.cylinder_sides;
  return options;
}

CancelToken PreparationToken(const PlanRequest& request, const CancelToken& cancel) {
  if (!(request.time_limit_s > 0.0)) return cancel;
  return cancel.WithDeadline(CancelToken::Clock::now() +
                             std::chrono::duration_cast<CancelToken::Clock::duration>(
                                 std::chrono::duration<double>(request.time_limit_s)));
}

StabilityFn MakeStabilityFn(const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                            const StabilityOptions& options, std::shared_ptr<CheckCounts> counts,
                            CheckServices services) {
  return
      [&scene, geometry = std::move(geometry), options, counts = std::move(counts),
       services = std::move(services)](uint64_t mask, const CancelToken& token) -> Result<Verdict> {
        if (services.memory != nullptr) {
          if (std::optional<CheckOutcome> known = services.memory->Recall(mask)) {
            if (counts) {
              ++counts->remembered;
              if (known->decided_by_statics) ++counts->decided_by_statics;
            }
            return known->verdict;
          }
        }
        CheckOutcome outcome;
        if (services.remote) {
          auto remote = services.remote(mask, token);
          if (!remote) return tl::unexpected(remote.error());
          outcome = *remote;
        } else {
          auto report = CheckStability(scene, *geometry, mask, options, token);
          if (!report) return tl::unexpected(report.error());
          outcome = CheckOutcome{report->verdict, report->decided_by_statics};
        }
        if (outcome.decided_by_statics && counts) ++counts->decided_by_statics;
        if (services.memory != nullptr) services.memory->Remember(mask, outcome);
        return outcome.verdict;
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
                           const ProgressFn& progress, const CancelToken& cancel,
                           const CheckServices& services) {
  if (!geometry || geometry->bodies.size() != scene.bodies.size()) {
    std::fprintf(stderr, "RunPlan: geometry does not belong to the scene\n");
    std::abort();
  }
  auto contacts = BuildContactGraph(scene, {}, PreparationToken(request, cancel));
  if (!contacts) return tl::unexpected(contacts.error());
  PlanInput input;
  input.root = scene.MovableMask();
  input.demonstrations = demonstrations;
  input.contact_graph = &*contacts;
  PlanOptions options;
  options.optimizations = request.optimizations;
  options.max_configurations = request.max_configurations;
  options.time_limit_s = request.time_limit_s;
  auto counts = std::make_shared<CheckCounts>();
  const StabilityFn stability =
      MakeStabilityFn(scene, std::move(geometry), request.stability, counts, services);
  auto result = BuildDisassemblyGraph(input, stability, options, runner, progress, cancel);
  if (result) {
    result->counters.decided_by_statics = counts->decided_by_statics.load();
    result->counters.remembered = counts->remembered.load();
  }
  return result;
}

namespace {

// Runs `search` on a GoalInput wired like the graph's.
template <class Search>
auto WithGoalInput(const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                   const PlanRequest& request, const CancelToken& cancel,
                   const CheckServices& services, Search&& search)
    -> decltype(search(std::declval<GoalInput&>())) {
  auto contacts = BuildContactGraph(scene, {}, PreparationToken(request, cancel));
  if (!contacts) return tl::unexpected(contacts.error());
  GoalInput input;
  input.scene = &scene;
  input.geometry = geometry.get();
  input.contact_graph = &*contacts;
  auto counts = std::make_shared<CheckCounts>();
  input.stability = MakeStabilityFn(scene, geometry, request.stability, counts, services);
  input.max_configurations = request.max_configurations;
  input.time_limit_s = request.time_limit_s;
  auto result = search(input);
  if (result) {
    result->counters.decided_by_statics = counts->decided_by_statics.load();
    result->counters.remembered = counts->remembered.load();
  }
  return result;
}

// The motions a goal search asked for, planned once per (configuration, body) and kept so the
// answer can carry them.
class MotionMemo {
 public:
  MotionMemo(const Scene& scene, std::shared_ptr<const MotionGeometry> geometry,
             RemovalOptions options, TaskRunner& runner)
      : scene_(scene), geometry_(std::move(geometry)), options_(options), runner_(runner) {}

  Result<bool> Removable(uint64_t configuration, int body, const CancelToken& cancel) {
    const auto key = std::make_pair(configuration, body);
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto it = done_.find(key);
      if (it != done_.end()) return it->second.found;
    }
    auto world =
        CollisionWorld::Create(scene_, geometry_, body, configuration & ~(uint64_t{1} << body));
    if (!world) return tl::unexpected(world.error());
    auto removal = PlanRemoval(*world, options_, runner_, cancel);
    if (!removal) return tl::unexpected(removal.error());
    std::lock_guard<std::mutex> lock(mu_);
    return done_.emplace(key, std::move(*removal)).first->second.found;
  }

  /// The removals of `bodies` in order from `root`, as planned (each was asked for).
  MotionPlan Plan(uint64_t root, const std::vector<int>& bodies) const {
    MotionPlan plan;
    plan.complete = true;
    uint64_t at = root;
    std::lock_guard<std::mutex> lock(mu_);
    for (int b : bodies) {
      auto it = done_.find(std::make_pair(at, b));
      if (it == done_.end() || !it->second.found) {
        plan.complete = false;
        break;
      }
      plan.steps.push_back(it->second);
      plan.planning_time_s += it->second.planning_time_s;
      at &= ~(uint64_t{1} << b);
    }
    return plan;
  }

 private:
  const Scene& scene_;
  std::shared_ptr<const MotionGeometry> geometry_;
  RemovalOptions options_;
  TaskRunner& runner_;
  mutable std::mutex mu_;
  std::map<std::pair<uint64_t, int>, RemovalResult> done_;
};

// The memo of a request that asks for motions (null otherwise), wired into `input`.
Result<std::shared_ptr<MotionMemo>> WireMotions(const Scene& scene, const PlanRequest& request,
                                                TaskRunner& runner, GoalInput* input) {
  if (!request.motions) return std::shared_ptr<MotionMemo>();
  auto geometry = BuildMotionGeometry(scene);
  if (!geometry) return tl::unexpected(geometry.error());
  RemovalOptions options;
  options.rrt_time_limit_s = request.motion_time_limit_s;
  auto memo = std::make_shared<MotionMemo>(scene, *geometry, options, runner);
  input->removal = [memo](uint64_t configuration, int body, const CancelToken& cancel) {
    return memo->Removable(configuration, body, cancel);
  };
  return memo;
}

}  // namespace

Result<RemovableResult> RunRemovable(const Scene& scene,
                                     std::shared_ptr<const SceneGeometry> geometry,
                                     const PlanRequest& request, TaskRunner& runner,
                                     const ProgressFn& progress, const CancelToken& cancel,
                                     const CheckServices& services) {
  return WithGoalInput(scene, std::move(geometry), request, cancel, services,
                       [&](GoalInput& input) {
                         return FindRemovable(input, request.from, runner, progress, cancel);
                       });
}

Result<SequenceResult> RunSequence(const Scene& scene,
                                   std::shared_ptr<const SceneGeometry> geometry,
                                   const PlanRequest& request, TaskRunner& runner,
                                   const ProgressFn& progress, const CancelToken& cancel,
                                   const CheckServices& services) {
  return WithGoalInput(scene, std::move(geometry), request, cancel, services,
                       [&](GoalInput& input) -> Result<SequenceResult> {
                         auto memo = WireMotions(scene, request, runner, &input);
                         if (!memo) return tl::unexpected(memo.error());
                         auto result = FindSequence(input, runner, progress, cancel);
                         if (result && *memo && result->found) {
                           result->motions = (*memo)->Plan(scene.MovableMask(), result->sequence);
                         }
                         return result;
                       });
}

Result<FreeResult> RunFree(const Scene& scene, std::shared_ptr<const SceneGeometry> geometry,
                           const PlanRequest& request, TaskRunner& runner,
                           const ProgressFn& progress, const CancelToken& cancel,
                           const CheckServices& services) {
  return WithGoalInput(scene, std::move(geometry), request, cancel, services,
                       [&](GoalInput& input) -> Result<FreeResult> {
                         auto memo = WireMotions(scene, request, runner, &input);
                         if (!memo) return tl::unexpected(memo.error());
                         auto result =
                             FindFewestRemovals(input, request.target, runner, progress, cancel);
                         if (result && *memo && result->found) {
                           std::vector<int> bodies = result->removals;
                           bodies.push_back(result->target);
                           result->motions = (*memo)->Plan(scene.MovableMask(), bodies);
                         }
                         return result;
                       });
}

}  // namespace dismantle
