#pragma once
// `dismantle serve`: the store, the job workers and the HTTP server in one process, with
// recovery at start-up and a graceful stop on SIGTERM or SIGINT.

#include <string>
#include <vector>

#include "api/service.h"
#include "api/web_assets.h"
#include "server/http_server.h"

namespace dismantle {

struct ServeConfig {
  HttpServerOptions http;
  std::string db_path = "data/dismantle.db";
  /// The database may grow to this many bytes (0: the disk's size).
  int64_t max_db_bytes = 0;
  int workers = 1;  ///< plan jobs run at once
  /// A shared store: how long a job's lease lasts without renewal (renewed every third of it).
  double lease_s = 30.0;
  /// A shared store with workers > 0: threads that run any plan's checks (0: the cores).
  int check_threads = 0;
  api::ServiceLimits limits;
  /// Bounds of the in-memory cache of prepared scene geometry.
  api::GeometryCacheLimits geometry_cache;
  std::string log_level = "info";
  /// Scene files stored at start-up unless a scene of the same name exists (the examples).
  std::vector<std::string> load_scenes;
  /// Folders besides a scene file's own whose mesh files --load may read.
  std::vector<std::string> load_mesh_roots;
  /// The viewer's files (web/) and the npm packages it imports (node_modules/).
  std::string web_root;
  std::string vendor_root;
  /// API tokens (api/tokens.h); required when the server binds anything but loopback. A file
  /// that does not exist is created with one write token, printed once.
  std::string auth_token_file;
  /// Host names served besides localhost, 127.0.0.1, ::1 and the bound address.
  std::vector<std::string> allowed_hosts;
};

/// Runs the server until SIGTERM/SIGINT. Returns the process exit code: 0 after a graceful
/// stop, 1 when the store or the socket cannot be opened (another server holds the database,
/// the port is taken).
int RunServe(const ServeConfig& config);

}  // namespace dismantle
