#include "api/motion_job.h"

#include <nlohmann/json.hpp>

#include "api/json_parse.h"
#include "api/motion_json.h"

namespace dismantle {

using nlohmann::json;

Result<MotionRequest> ParseMotionRequest(std::string_view json_text, int max_threads) {
  MotionRequest request;
  if (json_text.find_first_not_of(" \t\r\n") == std::string_view::npos) return request;
  auto parsed = ParseJson(json_text);
  if (!parsed) return tl::unexpected(parsed.error());
  const json& j = *parsed;
  if (!j.is_object()) return FailField("", "a motion request is a JSON object");
  std::vector<FieldViolation> bad;
  for (const auto& [key, value] : j.items()) {
    const std::string pointer = "/" + EscapePointerToken(key);
    if (key == "sequence") {
      if (!value.is_array() || value.empty() || value.size() > 64) {
        bad.push_back({pointer, "must be an array of 1 to 64 body ids in removal order"});
        continue;
      }
      for (size_t i = 0; i < value.size(); ++i) {
        if (!value[i].is_number_integer() || value[i].get<int64_t>() < INT32_MIN ||
            value[i].get<int64_t>() > INT32_MAX) {
          bad.push_back({pointer + "/" + std::to_string(i), "must be a body id"});
        } else {
          request.sequence.push_back(value[i].get<int>());
        }
      }
    } else if (key == "seed") {
      if (!value.is_number_integer() || value.get<int64_t>() < 0 ||
          value.get<int64_t>() > UINT32_MAX) {
        bad.push_back({pointer, "must be an integer from 0 to 4294967295"});
      } else {
        request.seed = static_cast<uint32_t>(value.get<int64_t>());
      }
    } else if (key == "threads") {
      if (!value.is_number_integer() || value.get<int64_t>() < 1 ||
          value.get<int64_t>() > max_threads) {
        bad.push_back({pointer, "must be an integer from 1 to " + std::to_string(max_threads)});
      } else {
        request.threads = value.get<int>();
      }
    } else if (key == "total_time_limit_s") {
      if (!value.is_number() || !(value.get<double>() > 0.0) || value.get<double>() > 3600.0) {
        bad.push_back({pointer, "must be a number > 0 and <= 3600 (seconds for the whole job)"});
      } else {
        request.total_time_limit_s = value.get<double>();
      }
    } else if (key == "time_limit_s") {
      if (!value.is_number() || !(value.get<double>() > 0.0) || value.get<double>() > 600.0) {
        bad.push_back({pointer, "must be a number > 0 and <= 600 (seconds of RRT per body)"});
      } else {
        request.time_limit_s = value.get<double>();
      }
    } else {
      bad.push_back({pointer, "unknown field"});
    }
  }
  if (!bad.empty()) return Fail(ErrorCode::kInvalidArgument, "invalid motion request", bad);
  return request;
}

std::string MotionRequestToJson(const MotionRequest& request) {
  json j{{"sequence", request.sequence},
         {"seed", request.seed},
         {"time_limit_s", request.time_limit_s},
         {"total_time_limit_s", request.total_time_limit_s}};
  if (request.threads > 0) j["threads"] = request.threads;
  return j.dump();
}

Result<bool> ValidateMotionSequence(const Scene& scene, const std::vector<int>& sequence) {
  std::vector<FieldViolation> bad;
  uint64_t seen = 0;
  for (size_t i = 0; i < sequence.size(); ++i) {
    const std::string pointer = "/sequence/" + std::to_string(i);
    const int index = scene.IndexOf(sequence[i]);
    if (index < 0) {
      bad.push_back({pointer, "no body with id " + std::to_string(sequence[i])});
    } else if (scene.bodies[index].fixed) {
      bad.push_back({pointer, "body " + std::to_string(sequence[i]) + " is fixed"});
    } else if (seen & (uint64_t{1} << index)) {
      bad.push_back({pointer, "body " + std::to_string(sequence[i]) + " is repeated"});
    } else {
      seen |= uint64_t{1} << index;
    }
  }
  if (!bad.empty()) return Fail(ErrorCode::kInvalidArgument, "invalid sequence", bad);
  return true;
}

std::string MotionResultToJson(const MotionPlan& plan, const MotionRequest& request) {
  return MotionPlanToJson(plan, MotionOptions(request).nominal_speed);
}

}  // namespace dismantle
