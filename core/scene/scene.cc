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

}  // namespace dismantle
