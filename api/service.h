#pragma once
// The handlers of the HTTP API (docs/http-api.md), over the store and the job workers. Knows
// JSON and HTTP as data (api/http.h), not sockets: the server's adapter feeds it requests.

#include <atomic>
#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "api/geometry_cache.h"
#include "api/heavy_work.h"
#include "api/http.h"
#include "api/metrics.h"
#include "api/planning.h"
#include "api/scene_json.h"
#include "core/scene/validate.h"
#include "db/store.h"

namespace dismantle::api {

/// What the handlers need from the job workers (implemented by server/job_runner).
class JobControl {
 public:
  virtual ~JobControl() = default;
  /// A job was queued: a free worker should claim it.
  virtual void Wake() = 0;
  /// The running job `job_id` should stop (no-op if it is not running here).
  virtual void Cancel(const std::string& job_id) = 0;
  /// The latest progress document of a job running here, if any.
  virtual std::optional<std::string> LiveProgress(const std::string& job_id) = 0;
};

/// Limits on what clients may send.
struct ServiceLimits {
  size_t max_body_bytes = 8u << 20;   ///< JSON bodies
  size_t max_mesh_bytes = 32u << 20;  ///< mesh uploads
  SceneLimits scene;
  PlanLimits plan;
  int default_threads = 2;            ///< threads of a plan that does not ask
  int max_live_jobs = 100;            ///< queued + running; beyond: 429
  int max_live_jobs_per_client = 20;  ///< queued + running of one token (or address); 429
  int max_demonstrations = 64;        ///< per scene
  int max_event_streams = 16;         ///< concurrent server-sent event streams
  double event_poll_interval_s = 0.1;
  double event_keepalive_s = 15.0;
  /// Requests that compute on the HTTP thread (a scene's contact graph): how many at once and
  /// for how long each.
  HeavyWorkLimits heavy;
  /// Uploads (meshes, scenes) are refused (507) unless this much room would stay free in the
  /// store for jobs' results.
  int64_t storage_reserve_bytes = int64_t{64} << 20;
};

class Service {
 public:
  /// `geometry` (may be null) is the server's cache of prepared scene geometry: a deleted
  /// scene's entries are dropped from it.
  Service(db::Store& store, JobControl& jobs, ServiceLimits limits, Metrics& metrics,
          GeometryCache* geometry = nullptr);
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  /// Adds every route of the API to `router`.
  void Register(Router& router);

  /// Readiness (set by the server once recovery is done; cleared when it stops).
  void set_ready(bool ready) { ready_ = ready; }
  /// Asks open event streams to end (shutdown).
  void StopStreams() { stopping_ = true; }

  const ServiceLimits& limits() const { return limits_; }

 private:
  struct LoadedGraph;

  HttpResponse PostMesh(const HttpRequest& req);
  HttpResponse GetMesh(const HttpRequest& req);
  HttpResponse GetMeshData(const HttpRequest& req);
  HttpResponse DeleteMesh(const HttpRequest& req);
  HttpResponse PostScene(const HttpRequest& req);
  HttpResponse ListScenes(const HttpRequest& req);
  HttpResponse GetScene(const HttpRequest& req);
  HttpResponse DeleteScene(const HttpRequest& req);
  HttpResponse GetContacts(const HttpRequest& req);
  HttpResponse PostDemonstration(const HttpRequest& req);
  HttpResponse ListDemonstrations(const HttpRequest& req);
  HttpResponse PostPlan(const HttpRequest& req);
  HttpResponse ListJobs(const HttpRequest& req);
  HttpResponse GetJob(const HttpRequest& req);
  HttpResponse CancelJob(const HttpRequest& req);
  HttpResponse JobEvents(const HttpRequest& req);
  HttpResponse GetGraph(const HttpRequest& req);
  HttpResponse ListNodes(const HttpRequest& req);
  HttpResponse GetNode(const HttpRequest& req);
  HttpResponse ListSequences(const HttpRequest& req);
  HttpResponse PostQuery(const HttpRequest& req);
  HttpResponse PostMotion(const HttpRequest& req);
  HttpResponse ListMotions(const HttpRequest& req);
  HttpResponse Healthz(const HttpRequest& req);
  HttpResponse Readyz(const HttpRequest& req);
  HttpResponse MetricsText(const HttpRequest& req);
  HttpResponse OpenApi(const HttpRequest& req);

  HttpResponse Accept(db::JobRecord job, const HttpRequest& req);

  /// Loads a stored graph with its layout and counts (cached, a few graphs at a time).
  Result<std::shared_ptr<const LoadedGraph>> Graph(const std::string& id);
  /// The 507 answer when the store has no room for a write of about `bytes`.
  std::optional<HttpResponse> NoRoomFor(size_t bytes);
  /// The scene of `id`, parsed (meshes resolved from the store).
  Result<Scene> LoadScene(const std::string& id);

  db::Store& store_;
  JobControl& jobs_;
  ServiceLimits limits_;
  Metrics& metrics_;
  GeometryCache* const geometry_;
  std::atomic<bool> ready_{false};
  std::atomic<bool> stopping_{false};
  std::atomic<int> streams_{0};
  std::mutex load_mu_;  // held while a graph is loaded into the cache
  std::mutex cache_mu_;
  std::list<std::shared_ptr<const LoadedGraph>> cache_;  // most recently used first
  HeavyWork heavy_;
  // Contact graph answers by scene id, most recently used first (a scene never changes).
  std::mutex contacts_mu_;
  std::list<std::pair<std::string, std::shared_ptr<const std::string>>> contacts_;
};

/// A mesh resolver over the store: mesh ids are looked up, file paths refused (a server never
/// reads its own files on a client's behalf). Each mesh is parsed once per resolver (use one
/// per scene), however many parts name it.
MeshResolver StoreMeshResolver(db::Store& store);

/// Parses a stored scene document (as PostScene stored it).
Result<Scene> ParseStoredScene(db::Store& store, const std::string& json);

}  // namespace dismantle::api
