#include "api/geometry_cache.h"

#include <utility>

#include "core/geometry/geometry_codec.h"

namespace dismantle::api {

GeometryCache::GeometryCache(GeometryCacheLimits limits, db::Store* store, BuildFn build)
    : limits_(limits),
      store_(store),
      build_(build ? std::move(build)
                   : BuildFn([](const Scene& scene, const GeometryOptions& options,
                                const CancelToken& cancel) {
                       return BuildSceneGeometry(scene, options, cancel);
                     })) {}

Result<std::shared_ptr<const SceneGeometry>> GeometryCache::Get(const std::string& scene_id,
                                                                const Scene& scene,
                                                                const GeometryOptions& options,
                                                                const CancelToken& cancel) {
  const Key key{scene_id, GeometryOptionsKey(options)};
  std::shared_ptr<Slot> slot;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = entries_.find(key);
    if (it == entries_.end()) {
      lru_.push_front(key);
      it = entries_.emplace(key, Entry{std::make_shared<Slot>(), lru_.begin()}).first;
    } else {
      lru_.splice(lru_.begin(), lru_, it->second.position);
    }
    slot = it->second.slot;
  }
  // Waits here while another thread fills the same key.
  std::lock_guard<std::mutex> filling(slot->mu);
  if (slot->geometry) {
    std::lock_guard<std::mutex> lock(mu_);
    ++stats_.hits;
    return slot->geometry;
  }
  auto geometry = Fill(key, scene, options, cancel);
  std::lock_guard<std::mutex> lock(mu_);
  if (!geometry) {
    // Nothing to keep: the next request tries again.
    auto it = entries_.find(key);
    if (it != entries_.end() && it->second.slot == slot) {
      lru_.erase(it->second.position);
      entries_.erase(it);
    }
    return geometry;
  }
  slot->geometry = *geometry;
  slot->bytes = SceneGeometryBytes(**geometry);
  Admit(key, slot);
  return geometry;
}

Result<std::shared_ptr<const SceneGeometry>> GeometryCache::Fill(const Key& key, const Scene& scene,
                                                                 const GeometryOptions& options,
                                                                 const CancelToken& cancel) {
  if (store_ != nullptr) {
    auto stored = store_->GetSceneGeometry(key.first, key.second);
    if (stored && *stored) {
      auto decoded = (*stored)->format == kSceneGeometryFormat
                         ? DecodeSceneGeometry((*stored)->data)
                         : Result<SceneGeometry>(Fail(ErrorCode::kFailedPrecondition, "format"));
      // A blob is trusted only if it parses and fits the scene; else it is rebuilt over.
      if (decoded && decoded->bodies.size() == scene.bodies.size()) {
        std::lock_guard<std::mutex> lock(mu_);
        ++stats_.loads;
        return std::shared_ptr<const SceneGeometry>(
            std::make_shared<SceneGeometry>(std::move(*decoded)));
      }
      std::lock_guard<std::mutex> lock(mu_);
      ++stats_.rejected;
    }
  }
  auto built = build_(scene, options, cancel);
  if (!built) return built;
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++stats_.builds;
  }
  if (store_ != nullptr) {
    db::StoredGeometry blob;
    blob.format = kSceneGeometryFormat;
    blob.data = EncodeSceneGeometry(**built);
    (void)store_->PutSceneGeometry(key.first, key.second, blob);
  }
  return built;
}

void GeometryCache::Admit(const Key& key, const std::shared_ptr<Slot>& slot) {
  auto it = entries_.find(key);
  // Evicted (its scene deleted) while it was being filled: hand it out, do not keep it.
  if (it == entries_.end() || it->second.slot != slot) return;
  stats_.bytes += slot->bytes;
  // Oldest first; an entry still being filled (no geometry yet) is skipped, and the new entry
  // itself goes last, only if it alone exceeds the budget.
  auto over = [this] {
    return entries_.size() > limits_.max_entries || stats_.bytes > limits_.max_bytes;
  };
  for (auto pos = lru_.end(); over() && pos != lru_.begin();) {
    --pos;
    auto victim = entries_.find(*pos);
    if (victim->second.slot == slot || !victim->second.slot->geometry) continue;
    stats_.bytes -= victim->second.slot->bytes;
    ++stats_.evictions;
    entries_.erase(victim);
    pos = lru_.erase(pos);
  }
  if (over()) {
    stats_.bytes -= slot->bytes;
    ++stats_.evictions;
    lru_.erase(it->second.position);
    entries_.erase(it);
  }
}

void GeometryCache::Evict(const std::string& scene_id) {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto it = entries_.lower_bound(Key{scene_id, ""});
       it != entries_.end() && it->first.first == scene_id;) {
    if (it->second.slot->geometry) stats_.bytes -= it->second.slot->bytes;
    lru_.erase(it->second.position);
    it = entries_.erase(it);
  }
}

GeometryCacheStats GeometryCache::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  GeometryCacheStats out = stats_;
  out.entries = entries_.size();
  return out;
}

}  // namespace dismantle::api
