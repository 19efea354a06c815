#include "api/planning.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <utility>

#include <nlohmann/json.hpp>

#include "api/json_parse.h"
#include "api/stability_json.h"
#include "core/geometry/body_geometry.h"

namespace dismantle {

using nlohmann::json;

namespace {

// A body id of `scene` that names a movable body, as its index; a violation at `pointer` if not.
int MovableIndex(const Scene& scene, const json& value, const std::string& pointer,
                 std::vector<FieldViolation>* bad) {
  if (!value.is_number_integer()) {
    bad->push_back({pointer, "must be a body id (an integer)"});
    return -1;
  }
  const int64_t id = value.get<int64_t>();
  const int index = (id >= INT32_MIN && id <= INT32_MAX) ? scene.IndexOf(static_cast<int>(id)) : -1;
  if (index < 0) {
    bad->push_back({pointer, "no body with id " + std::to_string(id)});
    return -1;
  }
  if (scene.bodies[index].fixed) {
    bad->push_back({pointer, "body " + std::to_string(id) + " is fixed"});
    return -1;
  }
  return index;
}

}  // namespace

Result<PlanRequest> ParsePlanRequest(std::string_view json_text, const PlanLimits& limits,
                                     const Scene& scene) {
  PlanRequest request;
  if (json_text.find_first_not_of(" \t\r\n") == std::string_view::npos) return request;
  auto parsed = ParseJson(json_text);
  if (!parsed) return tl::unexpected(parsed.error());
  const json& j = *parsed;
  if (!j.is_object()) return FailField("", "a plan request is a JSON object");
  std::vector<FieldViolation> bad;
  for (const auto& [key, value] : j.items()) {
    const std::string pointer = "/" + EscapePointerToken(key);
    if (key == "optimizations") {
      std::string text;
      if (value.is_string()) {
        text = value.get<std::string>();
      } else if (value.is_array()) {
        for (size_t i = 0; i < value.size(); ++i) {
          if (!value[i].is_string()) {
            bad.push_back({pointer + "/" + std::to_string(i), "must be a letter A, B, C or D"});
            continue;
          }
          if (!text.empty()) text += "+";
          text += value[i].get<std::string>();
        }
        if (value.empty()) text = "none";
      } else {
        bad.push_back({pointer, "must be a list of letters (A, B, C, D) or \"none\""});
        continue;
      }
      auto o = ParseOptimizations(text, pointer);
      if (!o) {
        bad.insert(bad.end(), o.error().violations.begin(), o.error().violations.end());
      } else {
        request.optimizations = *o;
      }
    } else if (key == "threads") {
      if (!value.is_number_integer() || value.get<int64_t>() < 1 ||
          value.get<int64_t>() > limits.max_threads) {
        bad.push_back(
            {pointer, "must be an integer from 1 to " + std::to_string(limits.max_threads)});
      } else {
        request.threads = value.get<int>();
      }
    } else if (key == "max_configurations") {
      if (!value.is_number_integer() || value.get<int64_t>() < 1 ||
          value.get<int64_t>() > limits.max_configurations) {
        bad.push_back(
            {pointer, "must be an integer from 1 to " + std::to_string(limits.max_configurations)});
      } else {
        request.max_configurations = value.get<int64_t>();
      }
    } else if (key == "time_limit_s") {
      if (!value.is_number() || !(value.get<double>() > 0.0) ||
          value.get<double>() > limits.max_time_limit_s) {
        char range[64];
        std::snprintf(range, sizeof(range), "%g", limits.max_time_limit_s);
        bad.push_back({pointer, std::string("must be a number > 0 and <= ") + range});
      } else {
        request.time_limit_s = value.get<double>();
      }
    } else if (key == "goal") {
      auto goal = ParsePlanGoal(value.is_string() ? value.get<std::string>() : "", pointer);
      if (!goal) {
        bad.push_back({pointer, "must be \"graph\", \"sequence\", \"free\" or \"removable\""});
      } else {
        request.goal = *goal;
      }
    } else if (key == "target") {
      const int index = MovableIndex(scene, value, pointer, &bad);
      if (index >= 0) request.target = index;
    } else if (key == "from") {
      if (!value.is_array() || value.empty()) {
        bad.push_back({pointer, "must be a non-empty list of movable body ids"});
        continue;
      }
      uint64_t from = 0;
      for (size_t i = 0; i < value.size(); ++i) {
        const std::string item = pointer + "/" + std::to_string(i);
        const int index = MovableIndex(scene, value[i], item, &bad);
        if (index < 0) continue;
        if (from & (uint64_t{1} << index)) {
          bad.push_back({item, "body " + std::to_string(value[i].get<int64_t>()) + " is repeated"});
        }
        from |= uint64_t{1} << index;
      }
      request.from = from;
    } else if (key == "motions") {
      if (!value.is_boolean()) {
        bad.push_back({pointer, "must be true or false"});
      } else {
        request.motions = value.get<bool>();
      }
    } else if (key == "stability") {
      if (!value.is_object()) {
        bad.push_back({pointer, "must be an object of stability options"});
        continue;
      }
      auto options = ParseStabilityOptions(value.dump(), pointer);
      if (!options) {
        const Error& e = options.error();
        if (e.violations.empty()) {
          bad.push_back({pointer, e.message});
        } else {
          bad.insert(bad.end(), e.violations.begin(), e.violations.end());
        }
      } else {
        request.stability = *options;
      }
    } else {
      bad.push_back({pointer, "unknown field"});
    }
  }
  if (request.max_configurations > limits.max_configurations) {
    request.max_configurations = limits.max_configurations;
  }
  if (request.time_limit_s > limits.max_time_limit_s) {
    request.time_limit_s = limits.max_time_limit_s;
  }
  // What each goal needs, and only what it uses.
  if (j.contains("target") && request.goal != PlanGoal::kFree) {
    bad.push_back({"/target", "is only for \"goal\": \"free\""});
  } else if (request.goal == PlanGoal::kFree && !j.contains("target")) {
    bad.push_back({"/target", "is required with \"goal\": \"free\" (the body id to free)"});
  }
  if (j.contains("from") && request.goal != PlanGoal::kRemovable) {
    bad.push_back({"/from", "is only for \"goal\": \"removable\""});
  }
  if (request.motions && request.goal != PlanGoal::kSequence && request.goal != PlanGoal::kFree) {
    bad.push_back({"/motions", "is only for \"goal\": \"sequence\" or \"free\""});
  }
  if (!bad.empty()) return Fail(ErrorCode::kInvalidArgument, "invalid plan request", bad);
  return request;
}

std::string PlanRequestToJson(const PlanRequest& request, const Scene& scene) {
  json j;
  j["goal"] = PlanGoalName(request.goal);
  if (request.goal == PlanGoal::kFree && request.target >= 0) {
    j["target"] = scene.bodies[request.target].id;
  }
  if (request.from != 0) {
    json ids = json::array();
    for (size_t i = 0; i < scene.bodies.size() && i < 64; ++i) {
      if (request.from & (uint64_t{1} << i)) ids.push_back(scene.bodies[i].id);
    }
    j["from"] = std::move(ids);
  }
  if (request.motions) j["motions"] = true;
  json letters = json::array();
  const Optimizations& o = request.optimizations;
  if (o.a) letters.push_back("A");
  if (o.b) letters.push_back("B");
  if (o.c) letters.push_back("C");
  if (o.d) letters.push_back("D");
  j["optimizations"] = letters;
  if (request.threads > 0) j["threads"] = request.threads;
  j["max_configurations"] = request.max_configurations;
  j["time_limit_s"] = request.time_limit_s;
  j["stability"] = json::parse(StabilityOptionsToJson(request.stability));
  return j.dump();
}

Result<std::vector<std::vector<int>>> DemonstrationIndices(const Scene& scene,
                                                           const std::vector<std::vector<int>>& ids,
                                                           const std::string& prefix) {
  std::vector<std::vector<int>> out;
  std::vector<FieldViolation> bad;
  for (size_t d = 0; d < ids.size(); ++d) {
    std::vector<int> demo;
    uint64_t seen = 0;
    for (size_t k = 0; k < ids[d].size(); ++k) {
      const std::string pointer = prefix + "/" + std::to_string(d) + "/" + std::to_string(k);
      const int index = scene.IndexOf(ids[d][k]);
      if (index < 0) {
        bad.push_back({pointer, "no body with id " + std::to_string(ids[d][k])});
      } else if (scene.bodies[index].fixed) {
        bad.push_back({pointer, "body " + std::to_string(ids[d][k]) + " is fixed"});
      } else if (seen & (uint64_t{1} << index)) {
        bad.push_back({pointer, "body " + std::to_string(ids[d][k]) + " is repeated"});
      } else {
        seen |= uint64_t{1} << index;
        demo.push_back(index);
      }
    }
    out.push_back(std::move(demo));
  }
  if (!bad.empty()) return Fail(ErrorCode::kInvalidArgument, "invalid demonstrations", bad);
  return out;
}

std::string PlanProgressToJson(const PlanProgress& p) {
  return json{{"level", p.level},   {"levels", p.levels},     {"evaluated", p.evaluated},
              {"stable", p.stable}, {"attempts", p.attempts}, {"elapsed_s", p.elapsed_s}}
      .dump();
}

}  // namespace dismantle
