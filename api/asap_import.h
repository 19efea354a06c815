#pragma once
// Import of an ASAP (Tian et al., "ASAP: Automated Sequence Planning for Complex Robotic
// Assembly with Physical Feasibility") assembly config.json into a Dismantle scene JSON text.

#include <string>
#include <string_view>
#include <vector>

#include "core/common/error.h"

namespace dismantle {

/// How ASAP parts become bodies. ASAP part coordinates are in centimetres.
struct AsapImportOptions {
  std::string mesh_prefix;  ///< prepended to "<part>.obj" to form each body's mesh file
  double scale = 0.01;      ///< config and mesh units to metres (cm -> m)
  double density = 700.0;   ///< kg/m^3 (wood)
  double friction = 0.5;
  std::vector<int> fixed_ids;  ///< parts held fixed (e.g. the base)
  std::string name = "asap assembly";
};

/// Converts an ASAP config ({"<part>": {"final_state": [x, y, z, rx, ry, rz], ...}, ...}, angles
/// extrinsic x-y-z, i.e. our rpy) to a scene JSON text with one mesh body per part, sorted by id.
/// The result still has to go through ParseScene. Errors: kInvalidArgument naming the pointer.
Result<std::string> ImportAsapAssembly(std::string_view config_json,
                                       const AsapImportOptions& options = {});

}  // namespace dismantle
