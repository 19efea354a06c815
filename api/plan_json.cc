#include "api/plan_json.h"

#include <bit>

#include <nlohmann/json.hpp>

#include "api/motion_json.h"

namespace dismantle {

std::string PlanSummaryObjectJson(const PlanResult& result, const Scene& scene,
                                  const Optimizations& optimizations) {
  const PlanCounters& c = result.counters;
  nlohmann::json summary;
  summary["stable_configurations"] = c.stable_configurations;
  summary["sequences"] = c.sequences;
  summary["attempts"] = c.attempts;
  summary["fully_simulated"] = c.fully_simulated;
  summary["decided_by_A"] = c.decided_by_a;
  summary["decided_by_B"] = c.decided_by_b;
  summary["decided_by_C"] = c.decided_by_c;
  summary["decided_by_statics"] = c.decided_by_statics;
  summary["remembered"] = c.remembered;
  summary["evaluated"] = c.evaluated;
  summary["undecided"] = c.undecided;
  nlohmann::json undecided = nlohmann::json::array();
  for (uint64_t mask : c.undecided_configurations)
    undecided.push_back(MaskHex(mask));
  summary["undecided_configurations"] = std::move(undecided);
  summary["wall_seconds"] = c.wall_seconds;
  summary["truncated"] = c.truncated;
  summary["truncated_reason"] = c.truncated_reason;
  summary["optimizations"] = optimizations.ToString();
  nlohmann::json clusters = nlohmann::json::array();
  for (uint64_t cluster : result.root_clusters) {
    nlohmann::json ids = nlohmann::json::array();
    for (uint64_t rest = cluster; rest != 0; rest &= rest - 1) {
      ids.push_back(scene.bodies[std::countr_zero(rest)].id);
    }
    clusters.push_back(std::move(ids));
  }
  summary["clusters"] = std::move(clusters);
  return summary.dump();
}

std::string PlanSummaryToJson(const PlanResult& result, const Scene& scene,
                              const Optimizations& optimizations) {
  return "{\"summary\":" + PlanSummaryObjectJson(result, scene, optimizations) + "}";
}

namespace {

nlohmann::json Ids(const Scene& scene, const std::vector<int>& bodies) {
  nlohmann::json ids = nlohmann::json::array();
  for (int b : bodies)
    ids.push_back(scene.bodies[b].id);
  return ids;
}

nlohmann::json MaskIds(const Scene& scene, uint64_t mask) {
  nlohmann::json ids = nlohmann::json::array();
  for (uint64_t rest = mask; rest != 0; rest &= rest - 1)
    ids.push_back(scene.bodies[std::countr_zero(rest)].id);
  return ids;
}

nlohmann::json GoalCounters(const PlanCounters& c) {
  nlohmann::json j;
  j["attempts"] = c.attempts;
  j["evaluated"] = c.evaluated;
  j["stable_configurations"] = c.stable_configurations;
  j["decided_by_statics"] = c.decided_by_statics;
  j["remembered"] = c.remembered;
  j["undecided"] = c.undecided;
  nlohmann::json undecided = nlohmann::json::array();
  for (uint64_t mask : c.undecided_configurations)
    undecided.push_back(MaskHex(mask));
  j["undecided_configurations"] = std::move(undecided);
  j["wall_seconds"] = c.wall_seconds;
  j["truncated"] = c.truncated;
  j["truncated_reason"] = c.truncated_reason;
  return j;
}

// A goal's motions, as a motion job's result ({"steps", "complete", ...}).
nlohmann::json MotionsJson(const MotionPlan& plan) {
  return nlohmann::json::parse(MotionPlanToJson(plan, RemovalOptions().nominal_speed));
}

}  // namespace

std::string GoalSummaryJson(const PlanCounters& counters, PlanGoal goal) {
  nlohmann::json j = GoalCounters(counters);
  j["goal"] = PlanGoalName(goal);
  return j.dump();
}

std::string RemovableResultToJson(const RemovableResult& result, const Scene& scene) {
  nlohmann::json j;
  j["goal"] = "removable";
  j["from"] = MaskIds(scene, result.from);
  j["from_verdict"] = std::string(VerdictName(result.from_verdict));
  j["removable"] = Ids(scene, result.removable);
  nlohmann::json verdicts = nlohmann::json::array();
  for (const BodyVerdict& v : result.verdicts) {
    verdicts.push_back(
        {{"body", scene.bodies[v.body].id}, {"rest", std::string(VerdictName(v.rest))}});
  }
  j["verdicts"] = std::move(verdicts);
  j["counters"] = GoalCounters(result.counters);
  return j.dump();
}

std::string SequenceResultToJson(const SequenceResult& result, const Scene& scene) {
  nlohmann::json j;
  j["goal"] = "sequence";
  j["found"] = result.found;
  j["sequence"] = Ids(scene, result.sequence);
  if (!result.found) j["reason"] = result.reason;
  if (!result.motions.steps.empty()) j["motions"] = MotionsJson(result.motions);
  j["motions_blocked"] = result.motions_blocked;
  j["counters"] = GoalCounters(result.counters);
  return j.dump();
}

std::string FreeResultToJson(const FreeResult& result, const Scene& scene) {
  nlohmann::json j;
  j["goal"] = "free";
  j["found"] = result.found;
  j["target"] = scene.bodies[result.target].id;
  j["removals"] = Ids(scene, result.removals);
  if (!result.found) j["reason"] = result.reason;
  if (!result.motions.steps.empty()) j["motions"] = MotionsJson(result.motions);
  j["motions_blocked"] = result.motions_blocked;
  j["counters"] = GoalCounters(result.counters);
  return j.dump();
}

}  // namespace dismantle
