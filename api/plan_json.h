#pragma once
// JSON of a plan: the summary object shared by `dismantle plan --json` and the server.

#include <string>

#include "core/graph/graph_builder.h"
#include "core/planning/goals.h"
#include "core/planning/plan.h"
#include "core/scene/scene.h"

namespace dismantle {

/// The summary: stable_configurations, sequences (decimal string), attempts, fully_simulated,
/// decided_by_A, decided_by_B, decided_by_C, evaluated, wall_seconds, truncated,
/// truncated_reason, optimizations and clusters (the root's clusters as arrays of body ids).
/// Returns {"summary": {...}}, as `dismantle plan --json` prints it.
std::string PlanSummaryToJson(const PlanResult& result, const Scene& scene,
                              const Optimizations& optimizations);

/// The summary object alone (a job's and a graph's `summary` field).
std::string PlanSummaryObjectJson(const PlanResult& result, const Scene& scene,
                                  const Optimizations& optimizations);

/// The goals' results, body indices turned into ids: {"goal", "found", ..., "counters": {...}}.
/// removable: {"from": [ids], "from_verdict", "removable": [ids], "verdicts": [{"body", "rest"}]};
/// sequence: {"found", "sequence": [ids]}; free: {"found", "target": id, "removals": [ids]};
/// with motions asked, sequence and free add "motions" as a motion job's result (MotionPlanToJson:
/// the sequence's removals, or free's removals then the target's).
std::string RemovableResultToJson(const RemovableResult& result, const Scene& scene);
std::string SequenceResultToJson(const SequenceResult& result, const Scene& scene);
std::string FreeResultToJson(const FreeResult& result, const Scene& scene);

/// A goal's job summary: its counters as in the graph's summary ("attempts", "evaluated",
/// "stable_configurations", "decided_by_statics", "undecided", "undecided_configurations",
/// "wall_seconds", "truncated", "truncated_reason") and "goal".
std::string GoalSummaryJson(const PlanCounters& counters, PlanGoal goal);

}  // namespace dismantle
