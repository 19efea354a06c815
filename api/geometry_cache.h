#pragma once
// The prepared contact geometry of stored scenes (convex decomposition, hulls, simplification),
// built once per scene and geometry options and shared by every plan on that scene, instead of
// once per plan. In memory: a least-recently-used cache bounded in entries and bytes. Below it,
// optionally, the store's scene_geometry table, so that a restarted server reads the geometry
// back instead of decomposing again. Scenes never change, so an entry is only dropped for room
// or when its scene is deleted.
//
// Thread-safe. Concurrent requests for one key build it once (the others wait for it);
// different keys build in parallel. A geometry handed out stays valid for as long as its holder
// keeps the shared_ptr, even if it is evicted meanwhile.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>

#include "core/common/error.h"
#include "core/geometry/body_geometry.h"
#include "core/scene/scene.h"
#include "db/store.h"

namespace dismantle::api {

/// Bounds of the in-memory cache.
struct GeometryCacheLimits {
  size_t max_entries = 64;
  size_t max_bytes = size_t{256} << 20;  ///< SceneGeometryBytes summed over the entries
};

/// What the cache has done since it was made.
struct GeometryCacheStats {
  int64_t hits = 0;       ///< answered from memory
  int64_t loads = 0;      ///< read back from the store
  int64_t builds = 0;     ///< built (decomposed) here
  int64_t rejected = 0;   ///< stored blobs refused (other format, corrupt, wrong scene) and rebuilt
  int64_t evictions = 0;  ///< entries dropped for room
  size_t entries = 0;
  size_t bytes = 0;
};

class GeometryCache {
 public:
  /// Builds the geometry of a scene (BuildSceneGeometry unless a test counts calls).
  using BuildFn = std::function<Result<std::shared_ptr<const SceneGeometry>>(
      const Scene&, const GeometryOptions&, const CancelToken&)>;

  /// `store` (may be null: memory only) keeps built geometry across restarts; it must outlive
  /// the cache.
  explicit GeometryCache(GeometryCacheLimits limits = {}, db::Store* store = nullptr,
                         BuildFn build = {});
  GeometryCache(const GeometryCache&) = delete;
  GeometryCache& operator=(const GeometryCache&) = delete;

  /// The geometry of stored scene `scene_id` (parsed as `scene`) with `options`: from memory,
  /// else from the store, else built (and then kept in both). `cancel` stops a build (nothing is
  /// kept; a caller waiting for the same key builds with its own token). Errors: those of the
  /// build, kCancelled among them; a store that fails to read or write is not an error (the
  /// geometry is built, or not kept).
  Result<std::shared_ptr<const SceneGeometry>> Get(const std::string& scene_id, const Scene& scene,
                                                   const GeometryOptions& options,
                                                   const CancelToken& cancel = CancelToken());

  /// Drops every entry of `scene_id` from memory (its stored rows go with the scene's row).
  void Evict(const std::string& scene_id);

  GeometryCacheStats stats() const;

 private:
  using Key = std::pair<std::string, std::string>;  // scene id, GeometryOptionsKey
  // One key's geometry; `mu` is held while it is loaded or built.
  struct Slot {
    std::mutex mu;
    std::shared_ptr<const SceneGeometry> geometry;
    size_t bytes = 0;
  };
  struct Entry {
    std::shared_ptr<Slot> slot;
    std::list<Key>::iterator position;  // in lru_
  };

  // Loads or builds the slot's geometry (slot->mu held by the caller).
  Result<std::shared_ptr<const SceneGeometry>> Fill(const Key& key, const Scene& scene,
                                                    const GeometryOptions& options,
                                                    const CancelToken& cancel);
  // Accounts a filled slot and evicts least-recently-used entries beyond the limits
  // (mu_ held by the caller).
  void Admit(const Key& key, const std::shared_ptr<Slot>& slot);

  const GeometryCacheLimits limits_;
  db::Store* const store_;
  const BuildFn build_;
  mutable std::mutex mu_;
  std::map<Key, Entry> entries_;
  std::list<Key> lru_;  // most recently used first
  GeometryCacheStats stats_;
};

}  // namespace dismantle::api
