#include "core/scene/scene.h"

namespace dismantle {

int Scene::IndexOf(int id) const {
  for (size_t i = 0; i < bodies.size(); ++i) {
    if (bodies[i].id == id) return static_cast<int>(i);
  }
  return -1;
}

uint64_t Scene::MovableMask() const {
  uint64_t mask = 0;
  for (size_t i = 0; i < bodies.size() && i < static_cast<size_t>(kMaxBodies); ++i) {
    if (!bodies[i].fixed) mask |= uint64_t{1} << i;
  }
  return mask;
}

std::vector<std::vector<int>> Scene::DemonstrationIndices() const {
  std::vector<std::vector<int>> out;
  for (const std::vector<int>& demo : demonstrations) {
    std::vector<int> indices;
    for (int id : demo)
      indices.push_back(IndexOf(id));
    out.push_back(std::move(indices));
  }
  return out;
}

}  // namespace dismantle
