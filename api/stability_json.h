#pragma once
// JSON codecs for the stability check: options in, report out. Shared by the CLI and the server.

#include <string>
#include <string_view>
#include <vector>

#include "core/common/error.h"
#include "core/physics/stability.h"

namespace dismantle {

/// Sets one stability option by its JSON name ("simulated_time", "contact_sink", ...).
/// Errors: kInvalidArgument naming `pointer` when the name is unknown.
Result<bool> SetStabilityOption(StabilityOptions& options, std::string_view name, double value,
                                const std::string& pointer);

/// Names of every stability option, in documentation order.
std::vector<std::string> StabilityOptionNames();

/// Parses a JSON object of stability options over the defaults, then validates them; errors
/// name fields as "<prefix>/<name>".
Result<StabilityOptions> ParseStabilityOptions(std::string_view json_object,
                                               const std::string& prefix = "");

/// The options as a JSON object (every field).
std::string StabilityOptionsToJson(const StabilityOptions& options);

/// The report as one JSON object: verdict ("stable", "unstable" or "undecided"), stable,
/// first_mover (id or null), reason, max_linear_speed, max_angular_speed, simulated_time,
/// wall_time, steps, realizations, attempts, fallback, plus `bodies` (the ids checked).
std::string StabilityReportToJson(const StabilityReport& report, const std::vector<int>& bodies);

}  // namespace dismantle
