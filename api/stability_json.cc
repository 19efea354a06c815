#include "api/stability_json.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "api/json_parse.h"

namespace dismantle {
namespace {

using Json = nlohmann::json;

struct DoubleField {
  const char* name;
  double StabilityOptions::*member;
};
struct IntField {
  const char* name;
  int StabilityOptions::*member;
};

constexpr DoubleField kDoubleFields[] = {
    {"simulated_time", &StabilityOptions::simulated_time},
    {"settle_time", &StabilityOptions::settle_time},
    {"settle_damping", &StabilityOptions::settle_damping},
    {"settle_angular_damping", &StabilityOptions::settle_angular_damping},
    {"check_interval", &StabilityOptions::check_interval},
    {"settle_hunt_crossley", &StabilityOptions::settle_hunt_crossley},
    {"settle_drive_accel", &StabilityOptions::settle_drive_accel},
    {"lin_vel_threshold", &StabilityOptions::lin_vel_threshold},
    {"ang_vel_threshold", &StabilityOptions::ang_vel_threshold},
    {"rest_lin_vel", &StabilityOptions::rest_lin_vel},
    {"rest_ang_vel", &StabilityOptions::rest_ang_vel},
    {"drift_tolerance", &StabilityOptions::drift_tolerance},
    {"vertical_tolerance", &StabilityOptions::vertical_tolerance},
    {"settle_vertical_tolerance", &StabilityOptions::settle_vertical_tolerance},
    {"rotation_tolerance_deg", &StabilityOptions::rotation_tolerance_deg},
    {"contact_sink", &StabilityOptions::contact_sink},
    {"min_stiffness", &StabilityOptions::min_stiffness},
    {"hunt_crossley", &StabilityOptions::hunt_crossley},
    {"transition_velocity", &StabilityOptions::transition_velocity},
    {"penetration_tolerance", &StabilityOptions::penetration_tolerance},
    {"initial_preload", &StabilityOptions::initial_preload},
    {"accuracy", &StabilityOptions::accuracy},
    {"max_wall_time_s", &StabilityOptions::max_wall_time_s},
};
constexpr IntField kIntFields[] = {
    {"cylinder_sides", &StabilityOptions::cylinder_sides},
    {"bdf_max_order", &StabilityOptions::bdf_max_order},
    {"max_fallbacks", &StabilityOptions::max_fallbacks},
    {"band_newton", &StabilityOptions::band_newton},
    {"equilibrium_preload", &StabilityOptions::equilibrium_preload},
    {"statics_certificate", &StabilityOptions::statics_certificate},
};

}  // namespace

Result<bool> SetStabilityOption(StabilityOptions& options, std::string_view name, double value,
                                const std::string& pointer) {
  if (!std::isfinite(value)) return FailField(pointer, "must be a finite number");
  for (const DoubleField& f : kDoubleFields) {
    if (name == f.name) {
      options.*f.member = value;
      return true;
    }
  }
  for (const IntField& f : kIntFields) {
    if (name == f.name) {
      if (value != std::floor(value) || std::abs(value) > 1e6) {
        return FailField(pointer, "must be an integer");
      }
      options.*f.member = static_cast<int>(value);
      return true;
    }
  }
  if (name == "max_steps") {
    if (value != std::floor(value) || value < 1 || value > 1e12) {
      return FailField(pointer, "must be a positive integer");
    }
    options.max_steps = static_cast<int64_t>(value);
    return true;
  }
  return FailField(pointer, "unknown stability option");
}

std::vector<std::string> StabilityOptionNames() {
  std::vector<std::string> names;
  for (const DoubleField& f : kDoubleFields)
    names.emplace_back(f.name);
  for (const IntField& f : kIntFields)
    names.emplace_back(f.name);
  names.emplace_back("max_steps");
  return names;
}

Result<StabilityOptions> ParseStabilityOptions(std::string_view json_object,
                                               const std::string& prefix) {
  Result<Json> parsed = ParseJson(json_object, prefix);
  if (!parsed) return tl::unexpected(parsed.error());
  const Json& j = *parsed;
  if (!j.is_object()) return FailField(prefix, "expected an object");
  StabilityOptions options;
  std::vector<FieldViolation> violations;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string pointer = prefix + "/" + it.key();
    if (!it.value().is_number()) {
      violations.push_back({pointer, "expected a number"});
      continue;
    }
    auto set = SetStabilityOption(options, it.key(), it.value().get<double>(), pointer);
    if (!set) {
      for (FieldViolation& v : set.error().violations)
        violations.push_back(std::move(v));
    }
  }
  if (!violations.empty()) {
    return Fail(ErrorCode::kInvalidArgument, "invalid stability options", std::move(violations));
  }
  if (auto ok = options.Validate(prefix); !ok) return tl::unexpected(ok.error());
  return options;
}

std::string StabilityOptionsToJson(const StabilityOptions& options) {
  Json j = Json::object();
  for (const DoubleField& f : kDoubleFields)
    j[f.name] = options.*f.member;
  for (const IntField& f : kIntFields)
    j[f.name] = options.*f.member;
  j["max_steps"] = options.max_steps;
  return j.dump();
}

std::string StabilityReportToJson(const StabilityReport& report, const std::vector<int>& bodies) {
  Json j;
  j["verdict"] = std::string(VerdictName(report.verdict));
  j["stable"] = report.stable;
  j["first_mover"] = report.first_mover >= 0 ? Json(report.first_mover) : Json(nullptr);
  j["reason"] = report.reason;
  j["max_linear_speed"] = report.max_linear_speed;
  j["max_angular_speed"] = report.max_angular_speed;
  j["simulated_time"] = report.simulated_time;
  j["wall_time"] = report.wall_time;
  j["steps"] = report.steps;
  j["realizations"] = report.realizations;
  j["jacobians"] = report.jacobians;
  j["factorizations"] = report.factorizations;
  j["newton_matrix"] = report.band_newton ? "band" : "dense";
  j["decided_by_statics"] = report.decided_by_statics;
  j["statics_seconds"] = report.statics_seconds;
  j["attempts"] = report.attempts;
  j["fallback"] = report.fallback;
  j["bodies"] = bodies;
  return j.dump();
}

}  // namespace dismantle
