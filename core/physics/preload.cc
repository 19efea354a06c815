#include "core/physics/preload.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace dismantle {

std::vector<double> PreloadSinks(const std::vector<BodyModel>& bodies,
                                 const std::vector<BodyPose>& poses, double per_level) {
  std::vector<double> sink(bodies.size(), 0.0);
  if (per_level <= 0.0) return sink;
  std::vector<size_t> order(bodies.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t x, size_t y) {
    return poses[x].center.z() < poses[y].center.z();
  });
  std::vector<int> level(bodies.size(), 0);
  for (size_t r = 0; r < order.size(); ++r) {
    const size_t k = order[r];
    if (bodies[k].fixed) continue;
    int below = 0;
    const auto [b_lo, b_hi] = WorldBox(bodies[k], poses[k]);
    const double sliver = kSupportSliver * bodies[k].geometry->size;
    for (size_t s = 0; s < r; ++s) {
      const size_t o = order[s];
      const auto [o_lo, o_hi] = WorldBox(bodies[o], poses[o]);
      const bool stacked = std::abs(o_hi.z() - b_lo.z()) <= sliver;
      const bool overlap =
          o_lo.x() < b_hi.x() && b_lo.x() < o_hi.x() && o_lo.y() < b_hi.y() && b_lo.y() < o_hi.y();
      if (stacked && overlap) below = std::max(below, level[o]);
    }
    level[k] = below + 1;
    sink[k] = per_level * level[k];
  }
  return sink;
}

}  // namespace dismantle
