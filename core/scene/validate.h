#pragma once
// Semantic validation of a Scene: everything that must hold before the scene reaches Simbody,
// FCL or OMPL. Also computes each body's mass properties.

#include "core/common/error.h"
#include "core/scene/scene.h"

namespace dismantle {

/// Limits that bound the work one scene can cause.
struct SceneLimits {
  int max_bodies = kMaxBodies;
  int max_triangles_per_mesh = 200000;
  int max_triangles_per_scene = 1000000;
  double max_coordinate = 1e3;  ///< |position|, |vertex| in metres
  double min_mass = 1e-6;       ///< kg
  double max_mass = 1e6;        ///< kg
  double max_mass_ratio = 1e6;  ///< heaviest / lightest non-fixed body
  double min_size = 1e-4;       ///< smallest shape dimension, m
  double max_size = 1e3;        ///< largest shape dimension, m
  int max_demonstrations = 64;
};

/// Validates `scene` and fills in `Body::mass_properties`. Every violation found is reported (not
/// only the first), each named by the JSON pointer of the scene format ("/bodies/3/shape/size/1").
/// Errors: kInvalidArgument with the violations.
Result<Scene> ValidateScene(Scene scene, const SceneLimits& limits = {});

}  // namespace dismantle
