#include "server/http_server.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <thread>

#include <httplib.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>

#include "server/http_connection.h"
#include "server/log_text.h"

namespace dismantle {

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) {
    return static_cast<char>(std::tolower(c));
  });
  return s;
}

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string DecodeComponent(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+') {
      out += ' ';
    } else if (s[i] == '%' && i + 2 < s.size() && HexValue(s[i + 1]) >= 0 &&
               HexValue(s[i + 2]) >= 0) {
      out += static_cast<char>(HexValue(s[i + 1]) * 16 + HexValue(s[i + 2]));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

// The query of the request target only: httplib also merges a form-encoded body into
// req.params, and a JSON body sent by `curl -d` is labelled form-encoded.
std::multimap<std::string, std::string> QueryOf(const std::string& target) {
  std::multimap<std::string, std::string> out;
  const size_t q = target.find('?');
  if (q == std::string::npos) return out;
  size_t start = q + 1;
  while (start < target.size()) {
    size_t amp = target.find('&', start);
    if (amp == std::string::npos) amp = target.size();
    const std::string item = target.substr(start, amp - start);
    if (!item.empty()) {
      const size_t eq = item.find('=');
      if (eq == std::string::npos) {
        out.emplace(DecodeComponent(item), "");
      } else {
        out.emplace(DecodeComponent(item.substr(0, eq)), DecodeComponent(item.substr(eq + 1)));
      }
    }
    start = amp + 1;
  }
  return out;
}

void Write(const api::HttpResponse& from, httplib::Response& to) {
  to.status = from.status;
  for (const auto& [name, value] : from.headers)
    to.set_header(name, value);
  if (from.stream) {
    auto stream = from.stream;
    to.set_chunked_content_provider(from.content_type, [stream](size_t, httplib::DataSink& sink) {
      stream([&sink](std::string_view chunk) {
        return sink.is_writable() && sink.write(chunk.data(), chunk.size());
      });
      sink.done();
      return true;
    });
    return;
  }
  if (!from.content_type.empty() || !from.body.empty()) {
    to.set_content(from.body,
                   from.content_type.empty() ? "application/octet-stream" : from.content_type);
  }
}

void WriteProblem(int status, const std::string& slug, const std::string& title,
                  const std::string& detail, httplib::Response& res) {
  Write(api::Problem(status, slug, title, detail), res);
}

// The connection this thread is serving (each connection is served by one thread throughout),
// so that the routing guard can set the body's deadline and the error handler can tell a
// deadline from a malformed request.
thread_local Connection* tls_connection = nullptr;
// Who sent the request being served (api::AdmissionVerdict::principal), from the routing
// guard to the dispatch.
thread_local std::string tls_principal;
// Set by the routing guard when it answers before the body is read: the bytes still on the
// wire are no next request, so the connection ends after this answer.
thread_local bool tls_body_unread = false;

// The longest path (after percent-decoding) routed at all.
constexpr size_t kMaxPathBytes = 2048;

// httplib's view of a Connection.
class ConnectionStream final : public httplib::Stream {
 public:
  explicit ConnectionStream(Connection& connection) : c_(connection) {}
  bool is_readable() const override { return c_.Readable(); }
  bool is_writable() const override { return c_.Writable(); }
  ssize_t read(char* ptr, size_t size) override { return c_.Read(ptr, size); }
  ssize_t write(const char* ptr, size_t size) override { return c_.Write(ptr, size); }
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.peer_ip();
    port = c_.peer_port();
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.local_ip();
    port = c_.local_port();
  }
  socket_t socket() const override { return c_.fd(); }

 private:
  Connection& c_;
};

// httplib's server with the connection loop replaced: the whole request (not each read) has a
// deadline, a client holds at most options.max_client_connections connection threads, and the
// wait for a keep-alive connection's next request ends as soon as the server stops.
class GuardedServer final : public httplib::Server {
 public:
  GuardedServer(const HttpServerOptions& options, api::Metrics& metrics)
      : options_(options), metrics_(metrics), slots_(options.max_client_connections) {}

  // What a 408 says.
  std::string RequestTimeoutDetail() const {
    return "the request did not arrive in time (headers within " +
           std::to_string(options_.header_timeout_s) + " s, a body at " +
           std::to_string(static_cast<int64_t>(options_.min_body_bytes_per_s)) +
           " bytes/s at least)";
  }

 private:
  bool process_and_close_socket(socket_t sock) override {
    int yes = 1;
    setsockopt(sock, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof(yes));
    Connection connection(sock, std::chrono::seconds(options_.read_timeout_s),
                          std::chrono::seconds(options_.write_timeout_s));
    const bool limited = !connection.peer_is_loopback() || options_.limit_loopback_clients;
    ClientSlots::Slot slot = limited ? slots_.Acquire(connection.peer_ip())
                                     : slots_.AcquireUnlimited(connection.peer_ip());
    if (!slot) {
      Refuse(connection, 503, "too-many-connections", "Too many connections",
             "this client already holds " + std::to_string(slots_.limit()) +
                 " connections (the limit per client); reuse one or retry later");
      return false;
    }
    ConnectionStream stream(connection);
    tls_connection = &connection;
    bool ok = false;
    const auto stopping = [this] {
      return svr_sock_ == INVALID_SOCKET;
    };
    for (int served = 0; served < std::max(1, options_.keep_alive_max_count); ++served) {
      const auto idle = std::chrono::seconds(options_.keep_alive_timeout_s);
      if (!connection.WaitForRequest(idle, stopping)) break;
      connection.SetReadDeadline(Connection::Clock::now() +
                                 std::chrono::seconds(options_.header_timeout_s));
      const size_t written = connection.bytes_written();
      bool closed = false;
      tls_body_unread = false;
      ok = process_request(stream, served + 1 == options_.keep_alive_max_count, closed, nullptr);
      if (connection.deadline_hit()) {
        // httplib gives up without an answer when the request line itself is cut short.
        if (connection.bytes_written() == written) {
          Refuse(connection, 408, "request-timeout", "Request timeout", RequestTimeoutDetail());
        }
        break;
      }
      if (tls_body_unread) connection.LingerOnClose();
      if (!ok || closed || tls_body_unread) break;
    }
    tls_connection = nullptr;
    return ok;
  }

  // Answers on a connection httplib is not reading (refused, or cut short) and counts it.
  void Refuse(Connection& connection, int status, const std::string& slug, const std::string& title,
              const std::string& detail) {
    const api::HttpResponse problem = api::Problem(status, slug, title, detail);
    std::string head = "HTTP/1.1 " + std::to_string(status) + " " + title + "\r\n";
    head += "Content-Type: " + problem.content_type + "\r\n";
    head += "Content-Length: " + std::to_string(problem.body.size()) + "\r\n";
    if (status == 503) head += "Retry-After: 1\r\n";
    head += "Connection: close\r\n\r\n";
    connection.WriteAll(head + problem.body);
    metrics_.ObserveRequest("-", "refused", status, 0.0);
    if (options_.access_log) {
      spdlog::info("{} connection refused: {} {}", Printable(connection.peer_ip()), status,
                   Printable(detail));
    }
  }

  const HttpServerOptions& options_;
  api::Metrics& metrics_;
  ClientSlots slots_;
};

}  // namespace

struct HttpServer::Impl {
  const api::Router& router;
  api::Metrics& metrics;
  const api::Admission* admission;
  HttpServerOptions options;
  GuardedServer server;
  std::atomic<int> listen_fd{-1};
  std::atomic<bool> stop_requested{false};
  std::atomic<bool> run_started{false};
  std::atomic<bool> run_exited{false};

  Impl(const api::Router& r, api::Metrics& m, const api::Admission* a, HttpServerOptions o)
      : router(r), metrics(m), admission(a), options(std::move(o)), server(options, metrics) {}

  void Dispatch(const httplib::Request& req, httplib::Response& res) {
    const auto start = std::chrono::steady_clock::now();
    api::HttpRequest in;
    in.method = req.method;
    in.path = req.path;
    in.query = QueryOf(req.target);
    for (const auto& [k, v] : req.headers)
      in.headers.emplace(Lower(k), v);
    in.body = req.body;
    in.remote_addr = req.remote_addr;
    in.principal = tls_principal.empty() ? "addr:" + req.remote_addr : tls_principal;
    if (Connection* connection = tls_connection) {
      in.client_gone = [connection] {
        return connection->PeerGone();
      };
    }
    bool path_known = false;
    const api::Route* route = router.Match(req.method, req.path, &in.params, &path_known);
    std::string route_name = "unmatched";
    if (route == nullptr) {
      if (path_known) {
        WriteProblem(405, "method-not-allowed", "Method not allowed",
                     req.method + " is not allowed on " + req.path, res);
      } else {
        WriteProblem(404, "not-found", "Not found", "no route for " + req.path, res);
      }
    } else {
      route_name = route->path_template;
      Write(route->handler(in), res);
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    metrics.ObserveRequest(req.method, route_name, res.status, seconds);
    if (options.access_log) {
      spdlog::info("{} \"{} {}\" {} {:.1f} ms", Printable(req.remote_addr), Printable(req.method),
                   Printable(req.path), res.status, seconds * 1e3);
    }
  }

  // Runs before the body is read: refuse what httplib 0.11.4 would otherwise accept unbounded.
  httplib::Server::HandlerResponse Guard(const httplib::Request& req, httplib::Response& res) {
    // An answer given here leaves any body unread: it ends the connection.
    auto unread = [&] {
      if ((req.has_header("Content-Length") && req.get_header_value("Content-Length") != "0") ||
          req.has_header("Transfer-Encoding")) {
        tls_body_unread = true;
        res.set_header("Connection", "close");
      }
    };
    auto reject = [&](int status, const char* slug, const char* title, const std::string& detail) {
      WriteProblem(status, slug, title, detail, res);
      unread();
      metrics.ObserveRequest(req.method, "rejected", status, 0.0);
      if (options.access_log) {
        spdlog::info("{} \"{} {}\" {} rejected: {}", Printable(req.remote_addr),
                     Printable(req.method), Printable(req.path), status, Printable(detail));
      }
      return httplib::Server::HandlerResponse::Handled;
    };
    // httplib matches every path against its routes' std::regex, whose matcher recurses once
    // per character: a path of 8,000 bytes overflowed a connection thread's stack under ASan.
    // No route of ours needs more than a few hundred.
    if (req.path.size() > kMaxPathBytes) {
      return reject(414, "uri-too-long", "URI too long",
                    "the path has " + std::to_string(req.path.size()) + " bytes; at most " +
                        std::to_string(kMaxPathBytes));
    }
    if (req.has_header("Transfer-Encoding")) {
      return reject(411, "length-required", "Length required",
                    "chunked or other transfer encodings are not accepted; send Content-Length");
    }
    if (req.has_header("Content-Encoding")) {
      const std::string enc = Lower(req.get_header_value("Content-Encoding"));
      if (enc != "identity") {
        return reject(415, "unsupported-media-type", "Unsupported media type",
                      "compressed bodies (Content-Encoding: " + enc + ") are not accepted");
      }
    }
    const bool has_body_method =
        req.method == "POST" || req.method == "PUT" || req.method == "PATCH";
    if (has_body_method && !req.has_header("Content-Length")) {
      return reject(411, "length-required", "Length required",
                    "a " + req.method + " needs a Content-Length header");
    }
    size_t length = 0;
    std::string length_text = "0";
    if (req.has_header("Content-Length")) {
      length_text = req.get_header_value("Content-Length");
      const bool digits = !length_text.empty() && length_text.size() <= 18 &&
                          std::all_of(length_text.begin(), length_text.end(), [](unsigned char c) {
                            return std::isdigit(c) != 0;
                          });
      if (!digits) {
        return reject(400, "bad-request", "Bad request", "Content-Length is not a number");
      }
      length = std::stoull(length_text);
    }
    // Host, Origin, token and media type, before the body is read.
    if (admission != nullptr) {
      std::multimap<std::string, std::string> headers;
      for (const auto& [k, v] : req.headers)
        headers.emplace(Lower(k), v);
      api::AdmissionVerdict verdict =
          admission->Check(req.method, req.path, headers, req.remote_addr, length > 0);
      if (verdict.refusal) {
        Write(*verdict.refusal, res);
        unread();
        metrics.ObserveRequest(req.method, "refused", verdict.refusal->status, 0.0);
        if (options.access_log) {
          spdlog::info("{} \"{} {}\" {} refused: {}", Printable(req.remote_addr),
                       Printable(req.method), Printable(req.path), verdict.refusal->status,
                       Printable(verdict.refusal->body));
        }
        return httplib::Server::HandlerResponse::Handled;
      }
      tls_principal = std::move(verdict.principal);
    } else {
      tls_principal = "addr:" + req.remote_addr;
    }
    if (req.has_header("Content-Length")) {
      const std::string& text = length_text;
      const size_t limit =
          req.path == "/v1/meshes" ? options.max_mesh_bytes : options.max_body_bytes;
      if (length > limit) {
        return reject(413, "payload-too-large", "Payload too large",
                      "the body has " + text + " bytes; the limit of " + req.path + " is " +
                          std::to_string(limit));
      }
      // The body must come at the least rate: a base of header_timeout_s, plus its length at
      // min_body_bytes_per_s.
      if (tls_connection != nullptr) {
        const double seconds =
            options.header_timeout_s +
            static_cast<double>(length) / std::max(1.0, options.min_body_bytes_per_s);
        tls_connection->SetReadDeadline(Connection::Clock::now() +
                                        std::chrono::duration_cast<Connection::Clock::duration>(
                                            std::chrono::duration<double>(seconds)));
      }
    }
    return httplib::Server::HandlerResponse::Unhandled;
  }
};

HttpServer::HttpServer(const api::Router& router, api::Metrics& metrics, HttpServerOptions options,
                       const api::Admission* admission)
    : impl_(std::make_unique<Impl>(router, metrics, admission, std::move(options))) {
  httplib::Server& svr = impl_->server;
  Impl* impl = impl_.get();
  const int threads = std::max(1, impl->options.threads);
  svr.new_task_queue = [threads] {
    return new httplib::ThreadPool(static_cast<size_t>(threads));
  };
  svr.set_tcp_nodelay(true);
  svr.set_keep_alive_max_count(static_cast<size_t>(impl->options.keep_alive_max_count));
  svr.set_keep_alive_timeout(impl->options.keep_alive_timeout_s);
  svr.set_read_timeout(impl->options.read_timeout_s, 0);
  svr.set_write_timeout(impl->options.write_timeout_s, 0);
  svr.set_payload_max_length(std::max(impl->options.max_body_bytes, impl->options.max_mesh_bytes));
  // SO_REUSEADDR only: the default SO_REUSEPORT lets a second server share the port silently.
  svr.set_socket_options([impl](socket_t sock) {
    int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
    impl->listen_fd = sock;
  });
  svr.set_pre_routing_handler([impl](const httplib::Request& req, httplib::Response& res) {
    return impl->Guard(req, res);
  });
  auto dispatch = [impl](const httplib::Request& req, httplib::Response& res) {
    impl->Dispatch(req, res);
  };
  // Every path, control characters included (".*" stops at a decoded newline, and httplib then
  // answered 404 by itself, past the log and the metrics).
  const std::string any = R"([\s\S]*)";
  svr.Get(any, dispatch);
  svr.Post(any, dispatch);
  svr.Put(any, dispatch);
  svr.Patch(any, dispatch);
  svr.Delete(any, dispatch);
  svr.Options(any, dispatch);
  svr.set_exception_handler(
      [](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
        std::string what = "unknown exception";
        try {
          if (ep) std::rethrow_exception(ep);
        } catch (const std::exception& e) {
          what = e.what();
        } catch (...) {
        }
        res.headers.clear();
        // The text goes to the log, never to the client.
        spdlog::error("unhandled exception in {} {}: {}", Printable(req.method),
                      Printable(req.path), Printable(what));
        WriteProblem(500, "internal", "Internal server error", "internal error", res);
      });
  // Errors httplib answers by itself (bad request line, 413 without our guard, 414...).
  svr.set_error_handler(httplib::Server::HandlerWithResponse(
      [impl](const httplib::Request& req, httplib::Response& res) {
        if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
        int status = res.status;
        std::string detail = status == 414   ? "the request line is too long"
                             : status == 413 ? "the body is too large"
                             : status == 400 ? "malformed request"
                                             : "request refused";
        std::string slug = status == 413   ? "payload-too-large"
                           : status == 414 ? "uri-too-long"
                                           : "bad-request";
        std::string title = status == 413   ? "Payload too large"
                            : status == 414 ? "URI too long"
                                            : "Bad request";
        if (tls_connection != nullptr && tls_connection->deadline_hit()) {
          status = 408;
          slug = "request-timeout";
          title = "Request timeout";
          detail = impl->server.RequestTimeoutDetail();
        }
        WriteProblem(status, slug, title, detail, res);
        res.status = status;
        impl->metrics.ObserveRequest(req.method.empty() ? "-" : req.method, "refused", status, 0.0);
        if (impl->options.access_log) {
          const std::string peer = tls_connection != nullptr ? tls_connection->peer_ip() : "";
          spdlog::info("{} \"{} {}\" {} refused: {}", Printable(peer), Printable(req.method),
                       Printable(req.path), status, detail);
        }
        return httplib::Server::HandlerResponse::Handled;
      }));
}

HttpServer::~HttpServer() {
  Stop();
}

Result<int> HttpServer::Bind() {
  httplib::Server& svr = impl_->server;
  int port = impl_->options.port;
  if (port == 0) {
    port = svr.bind_to_any_port(impl_->options.host);
    if (port < 0) {
      return Fail(ErrorCode::kUnavailable, "cannot bind " + impl_->options.host + ":0");
    }
  } else if (!svr.bind_to_port(impl_->options.host, port)) {
    return Fail(ErrorCode::kUnavailable,
                "cannot bind " + impl_->options.host + ":" + std::to_string(port) + " (in use?)");
  }
  // httplib listens with a backlog of 5; bursts of connects then stall for seconds.
  if (impl_->listen_fd >= 0) ::listen(impl_->listen_fd, impl_->options.listen_backlog);
  return port;
}

void HttpServer::Run() {
  impl_->run_started = true;
  if (!impl_->stop_requested) impl_->server.listen_after_bind();
  impl_->run_exited = true;
}

void HttpServer::Stop() {
  if (!impl_) return;
  impl_->stop_requested = true;
  // A Stop() that comes before Run() has started listening waits for it (httplib's stop() only
  // acts on a running server), or for Run() to see the request and return.
  for (int i = 0; i < 500; ++i) {
    if (impl_->server.is_running()) {
      impl_->server.stop();
      return;
    }
    if (impl_->run_exited || !impl_->run_started) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

}  // namespace dismantle
