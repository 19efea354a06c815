#include "api/motion_json.h"

#include <nlohmann/json.hpp>

namespace dismantle {
namespace {

using Json = nlohmann::json;

Json Vector(const Eigen::Vector3d& v) {
  return Json::array({v.x(), v.y(), v.z()});
}

Json StepJson(const RemovalResult& step) {
  Json out = Json::object();
  out["body"] = step.body;
  out["found"] = step.found;
  if (step.found) {
    out["method"] = RemovalMethodName(step.method);
    if (step.method == RemovalMethod::kStraight) out["direction"] = Vector(step.direction);
    Json path = Json::array();
    for (const TimedPose& p : step.path) {
      const Eigen::Quaterniond q = p.X_WB.q.normalized();
      path.push_back(Json{{"t", p.t},
                          {"position", Vector(p.X_WB.p)},
                          {"orientation", Json::array({q.w(), q.x(), q.y(), q.z()})}});
    }
    out["path"] = std::move(path);
    out["length"] = step.length;
  } else {
    out["reason"] = step.reason;
    out["blocked_by"] = step.blocked_by;
    out["blocked_by_ground"] = step.blocked_by_ground;
  }
  out["directions_tried"] = step.directions_tried;
  out["rrt_samples"] = step.rrt_samples;
  out["planning_time_s"] = step.planning_time_s;
  return out;
}

}  // namespace

std::string RemovalResultToJson(const RemovalResult& step, int indent) {
  return StepJson(step).dump(indent);
}

std::string MotionPlanToJson(const MotionPlan& plan, double nominal_speed, int indent) {
  Json steps = Json::array();
  for (const RemovalResult& step : plan.steps)
    steps.push_back(StepJson(step));
  Json out{{"steps", std::move(steps)},
           {"complete", plan.complete},
           {"planning_time_s", plan.planning_time_s},
           {"nominal_speed", nominal_speed}};
  return out.dump(indent);
}

}  // namespace dismantle
