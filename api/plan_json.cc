#include "api/plan_json.h"

#include <bit>

#include <nlohmann/json.hpp>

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

}  // namespace dismantle
