#include "api/asap_import.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>

#include <nlohmann/json.hpp>

#include "api/json_parse.h"

namespace dismantle {
namespace {

using json = nlohmann::json;
using ojson = nlohmann::ordered_json;

constexpr int kMaxParts = 64;

// Part names are decimal body ids.
bool ParsePartId(const std::string& name, int* id) {
  if (name.empty() || name.size() > 10) return false;
  auto [ptr, ec] = std::from_chars(name.data(), name.data() + name.size(), *id);
  return ec == std::errc() && ptr == name.data() + name.size() && *id >= 0 && *id <= 1000000000;
}

}  // namespace

Result<std::string> ImportAsapAssembly(std::string_view config_json,
                                       const AsapImportOptions& options) {
  Result<json> parsed = ParseJson(config_json);
  if (!parsed) {
    return Fail(ErrorCode::kInvalidArgument,
                "ASAP config is not valid JSON: " + parsed.error().message,
                parsed.error().violations);
  }
  const json& config = *parsed;
  if (!config.is_object() || config.empty()) {
    return FailField("", "expected an object of parts");
  }
  if (config.size() > static_cast<size_t>(kMaxParts)) {
    return FailField("", "more than 64 parts");
  }
  if (!std::isfinite(options.scale) || !(options.scale > 0.0)) {
    return Fail(ErrorCode::kInvalidArgument, "scale must be a positive number");
  }
  std::vector<FieldViolation> violations;
  std::map<int, std::vector<double>> parts;  // sorted by id
  for (auto it = config.begin(); it != config.end(); ++it) {
    const std::string ptr = "/" + it.key();
    int id = 0;
    if (!ParsePartId(it.key(), &id)) {
      violations.push_back({ptr, "part name must be a non-negative integer"});
      continue;
    }
    const json& part = it.value();
    if (!part.is_object() || !part.contains("final_state")) {
      violations.push_back({ptr + "/final_state", "required"});
      continue;
    }
    const json& state = part["final_state"];
    bool ok = state.is_array() && state.size() == 6;
    std::vector<double> values;
    for (size_t k = 0; ok && k < 6; ++k) {
      ok = state[k].is_number() && std::isfinite(state[k].get<double>());
      if (ok) values.push_back(state[k].get<double>());
    }
    if (!ok) {
      violations.push_back({ptr + "/final_state", "expected 6 numbers [x, y, z, rx, ry, rz]"});
      continue;
    }
    parts[id] = values;
  }
  if (!violations.empty()) {
    std::string message =
        "invalid ASAP config: " + violations.front().pointer + ": " + violations.front().detail;
    return Fail(ErrorCode::kInvalidArgument, std::move(message), std::move(violations));
  }

  ojson scene;
  scene["version"] = 1;
  scene["name"] = options.name;
  scene["ground"] = true;
  ojson bodies = ojson::array();
  for (const auto& [id, s] : parts) {
    ojson body;
    body["id"] = id;
    body["name"] = "part " + std::to_string(id);
    body["shape"] = {{"type", "mesh"},
                     {"file", options.mesh_prefix + std::to_string(id) + ".obj"},
                     {"scale", options.scale}};
    // ASAP's Euler angles are extrinsic x-y-z, R = Rz(rz) Ry(ry) Rx(rx): exactly our rpy.
    body["pose"] = {
        {"position", {s[0] * options.scale, s[1] * options.scale, s[2] * options.scale}},
        {"rpy", {s[3], s[4], s[5]}}};
    body["density"] = options.density;
    body["friction"] = options.friction;
    body["fixed"] = std::find(options.fixed_ids.begin(), options.fixed_ids.end(), id) !=
                    options.fixed_ids.end();
    bodies.push_back(std::move(body));
  }
  scene["bodies"] = std::move(bodies);
  return scene.dump(2);
}

}  // namespace dismantle
