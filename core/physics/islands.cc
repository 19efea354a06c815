#include "core/physics/islands.h"

#include <utility>

namespace dismantle {

using Eigen::Vector3d;

std::vector<std::vector<bool>> TouchingFree(const std::vector<BodyModel>& bodies,
                                            const std::vector<BodyPose>& poses, double margin) {
  std::vector<std::pair<Vector3d, Vector3d>> boxes;
  for (size_t k = 0; k < bodies.size(); ++k) {
    if (!bodies[k].fixed) boxes.push_back(WorldBox(bodies[k], poses[k]));
  }
  const size_t n = boxes.size();
  std::vector<std::vector<bool>> touching(n, std::vector<bool>(n, false));
  for (size_t i = 0; i < n; ++i) {
    touching[i][i] = true;
    for (size_t j = i + 1; j < n; ++j) {
      const bool apart = ((boxes[i].first - boxes[j].second).array() > margin).any() ||
                         ((boxes[j].first - boxes[i].second).array() > margin).any();
      touching[i][j] = touching[j][i] = !apart;
    }
  }
  return touching;
}

std::vector<uint64_t> Islands(const std::vector<BodyModel>& bodies,
                              const std::vector<BodyPose>& poses, double margin) {
  const std::vector<std::vector<bool>> touching = TouchingFree(bodies, poses, margin);
  std::vector<int> free;  // scene index of each free body
  for (const BodyModel& b : bodies) {
    if (!b.fixed) free.push_back(b.scene_index);
  }
  std::vector<bool> seen(free.size(), false);
  std::vector<uint64_t> islands;
  for (size_t f = 0; f < free.size(); ++f) {
    if (seen[f]) continue;
    uint64_t island = 0;
    std::vector<size_t> stack{f};
    seen[f] = true;
    while (!stack.empty()) {
      const size_t a = stack.back();
      stack.pop_back();
      island |= uint64_t{1} << free[a];
      for (size_t b = 0; b < free.size(); ++b) {
        if (touching[a][b] && !seen[b]) {
          seen[b] = true;
          stack.push_back(b);
        }
      }
    }
    islands.push_back(island);
  }
  return islands;
}

}  // namespace dismantle
