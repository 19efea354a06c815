#pragma once
// The initial pre-load of a check: each free body starts deeper by one sink per level of the
// stack it sits on, so that the integrator's first Newton matrix sees engaged contacts instead
// of surfaces exactly touching (half the cost of a check on stacks).

#include <vector>

#include <Eigen/Core>

#include "core/physics/body_model.h"
#include "core/physics/contact_model.h"

namespace dismantle {

/// A lower body supports another when its top is within this fraction of the upper body's size
/// of the upper body's bottom and their footprints overlap.
constexpr double kSupportSliver = 0.05;

/// The downward offset of every body, m: `per_level` times its level, where a body on nothing
/// free is level 1 and a body on others is one above the highest of them (interleaved parts,
/// such as a post standing in a hole, do not count). Fixed bodies get 0.
std::vector<double> PreloadSinks(const std::vector<BodyModel>& bodies,
                                 const std::vector<BodyPose>& poses, double per_level);

/// The downward offset of every body at which its vertical contacts carry it: the contact
/// force is linear in depth (k times the polygon's weight), so with the bodies moved straight
/// down (no tilt), balancing each free body's weight is a linear system over the free bodies,
/// solved once. The contact polygons are those at the `probe` sinks (PreloadSinks: every
/// support engaged); contacts whose normal is within about 25 degrees of vertical count. Returns
/// `probe` when gravity is not along -z or the system is singular (a body without vertical
/// support), and keeps every sink between 0 and 4 times the probe's largest.
std::vector<double> EquilibriumSinks(const std::vector<BodyModel>& bodies,
                                     const std::vector<BodyPose>& poses,
                                     const ContactParams& params, const Eigen::Vector3d& gravity,
                                     const std::vector<double>& probe);

}  // namespace dismantle
