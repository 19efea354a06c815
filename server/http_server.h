#pragma once
// The HTTP adapter: cpp-httplib (the only file that includes it is http_server.cc) in front of
// the api::Router, with the guards the Debian 0.11.4 build needs (body limits before the body is
// read, no chunked or compressed bodies, a real listen backlog, no SO_REUSEPORT, TCP_NODELAY).

#include <memory>
#include <string>

#include "api/admission.h"
#include "api/http.h"
#include "api/metrics.h"
#include "core/common/error.h"

namespace dismantle {

struct HttpServerOptions {
  std::string host = "127.0.0.1";
  int port = 8080;   ///< 0 picks a free port
  int threads = 32;  ///< connection threads (each keep-alive client holds one)
  size_t max_body_bytes = 8u << 20;
  size_t max_mesh_bytes = 32u << 20;  ///< for POST /v1/meshes
  int read_timeout_s = 5;
  int write_timeout_s = 10;
  int keep_alive_timeout_s = 5;
  int keep_alive_max_count = 100;
  /// A request's line and headers must arrive within this many seconds of its first byte
  /// (408 otherwise); its body within as many again plus its length at min_body_bytes_per_s.
  int header_timeout_s = 10;
  double min_body_bytes_per_s = 64 * 1024;
  /// Connection threads one client address may hold at once (503 beyond); 0: no limit.
  /// Loopback clients are not limited unless limit_loopback_clients (a proxy on this machine
  /// makes every client loopback).
  int max_client_connections = 8;
  bool limit_loopback_clients = false;
  int listen_backlog = 1024;
  bool access_log = true;
  std::string static_dir;  ///< served at / when set (the viewer)
};

class HttpServer {
 public:
  /// `admission` (may be null: every request admitted) checks each request's Host, Origin,
  /// token and media type before its body is read; it must outlive the server.
  HttpServer(const api::Router& router, api::Metrics& metrics, HttpServerOptions options,
             const api::Admission* admission = nullptr);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  /// Binds the listening socket; returns the port (the chosen one when options.port is 0).
  /// Errors: kUnavailable when the address is taken or cannot be bound.
  Result<int> Bind();
  /// Serves until Stop(); call after Bind().
  void Run();
  /// Stops accepting and returns Run() once open requests end. Safe from any thread.
  void Stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dismantle
