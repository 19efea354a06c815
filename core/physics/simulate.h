#pragma once
// One integration attempt of one configuration (Algorithm 2), on Simbody: set up the system,
// settle, run, judge. The header has only project types; simulate.cc includes Simbody.

#include <cstdint>

#include "core/common/cancel.h"
#include "core/common/error.h"
#include "core/geometry/body_geometry.h"
#include "core/physics/stability.h"
#include "core/scene/scene.h"

namespace dismantle {

/// Verdict stable or unstable, or undecided when the integrator fails or the attempt's budget
/// (options.max_wall_time_s, max_steps) runs out. `audit` (may be null) also differences
/// Simbody at every Newton matrix. Errors: kCancelled.
Result<StabilityReport> SimulateOnce(const Scene& scene, const SceneGeometry& geometry,
                                     uint64_t mask, const StabilityOptions& options,
                                     const CancelToken& cancel, JacobianAudit* audit);

}  // namespace dismantle
