#pragma once
// Which free bodies of a check touch, and the islands they form. Bodies that do not touch do
// not interact until one of them moves, so each island is checked on its own.

#include <cstdint>
#include <vector>

#include "core/physics/body_model.h"

namespace dismantle {

/// A symmetric adjacency over the free bodies, in body order: world boxes within `margin`
/// (each body touches itself).
std::vector<std::vector<bool>> TouchingFree(const std::vector<BodyModel>& bodies,
                                            const std::vector<BodyPose>& poses, double margin);

/// The islands: free bodies connected through touching ones (fixed bodies connect nothing), as
/// scene-index masks in order of their lowest body.
std::vector<uint64_t> Islands(const std::vector<BodyModel>& bodies,
                              const std::vector<BodyPose>& poses, double margin);

}  // namespace dismantle
