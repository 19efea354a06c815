#pragma once
// The initial pre-load of a check: each free body starts deeper by one sink per level of the
// stack it sits on, so that the integrator's first Newton matrix sees engaged contacts instead
// of surfaces exactly touching (half the cost of a check on stacks).

#include <vector>

#include "core/physics/body_model.h"

namespace dismantle {

/// A lower body supports another when its top is within this fraction of the upper body's size
/// of the upper body's bottom and their footprints overlap.
constexpr double kSupportSliver = 0.05;

/// The downward offset of every body, m: `per_level` times its level, where a body on nothing
/// free is level 1 and a body on others is one above the highest of them (interleaved parts,
/// such as a post standing in a hole, do not count). Fixed bodies get 0.
std::vector<double> PreloadSinks(const std::vector<BodyModel>& bodies,
                                 const std::vector<BodyPose>& poses, double per_level);

}  // namespace dismantle
