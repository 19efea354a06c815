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

}  // namespace

struct HttpServer::Impl {
  const api::Router& router;
  api::Metrics& metrics;
  HttpServerOptions options;
  httplib::Server server;
  std::atomic<int> listen_fd{-1};
  std::atomic<bool> stop_requested{false};
  std::atomic<bool> run_started{false};
  std::atomic<bool> run_exited{false};

  Impl(const api::Router& r, api::Metrics& m, HttpServerOptions o)
      : router(r), metrics(m), options(std::move(o)) {}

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
      spdlog::info("{} \"{} {}\" {} {:.1f} ms", req.remote_addr, req.method, req.path, res.status,
                   seconds * 1e3);
    }
  }

  // Runs before the body is read: refuse what httplib 0.11.4 would otherwise accept unbounded.
  httplib::Server::HandlerResponse Guard(const httplib::Request& req, httplib::Response& res) {
    auto reject = [&](int status, const char* slug, const char* title, const std::string& detail) {
      WriteProblem(status, slug, title, detail, res);
      metrics.ObserveRequest(req.method, "rejected", status, 0.0);
      if (options.access_log) {
        spdlog::info("{} \"{} {}\" {} rejected: {}", req.remote_addr, req.method, req.path, status,
                     detail);
      }
      return httplib::Server::HandlerResponse::Handled;
    };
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
    if (req.has_header("Content-Length")) {
      const std::string text = req.get_header_value("Content-Length");
      const bool digits = !text.empty() && text.size() <= 18 &&
                          std::all_of(text.begin(), text.end(), [](unsigned char c) {
                            return std::isdigit(c) != 0;
                          });
      if (!digits) {
        return reject(400, "bad-request", "Bad request", "Content-Length is not a number");
      }
      const size_t length = std::stoull(text);
      // httplib caps form-encoded bodies at 8 KiB with a bare 413; `curl -d` labels JSON so.
      const std::string type = Lower(req.get_header_value("Content-Type"));
      if (type.rfind("application/x-www-form-urlencoded", 0) == 0 && length > 8192) {
        return reject(415, "unsupported-media-type", "Unsupported media type",
                      "a form-encoded body over 8 KiB is refused; send the JSON with "
                      "Content-Type: application/json (curl: -H 'Content-Type: "
                      "application/json' --data-binary @file.json)");
      }
      const size_t limit =
          req.path == "/v1/meshes" ? options.max_mesh_bytes : options.max_body_bytes;
      if (length > limit) {
        return reject(413, "payload-too-large", "Payload too large",
                      "the body has " + text + " bytes; the limit of " + req.path + " is " +
                          std::to_string(limit));
      }
    }
    return httplib::Server::HandlerResponse::Unhandled;
  }
};

HttpServer::HttpServer(const api::Router& router, api::Metrics& metrics, HttpServerOptions options)
    : impl_(std::make_unique<Impl>(router, metrics, std::move(options))) {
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
  svr.Get(".*", dispatch);
  svr.Post(".*", dispatch);
  svr.Put(".*", dispatch);
  svr.Patch(".*", dispatch);
  svr.Delete(".*", dispatch);
  svr.Options(".*", dispatch);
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
        spdlog::error("unhandled exception in {} {}: {}", req.method, req.path, what);
        WriteProblem(500, "internal", "Internal server error", "internal error", res);
      });
  // Errors httplib answers by itself (bad request line, 413 without our guard, 414...).
  svr.set_error_handler(
      httplib::Server::HandlerWithResponse([](const httplib::Request&, httplib::Response& res) {
        if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
        const int status = res.status;
        const char* detail = status == 414   ? "the request line is too long"
                             : status == 413 ? "the body is too large"
                             : status == 400 ? "malformed request"
                                             : "request refused";
        WriteProblem(status, status == 413 ? "payload-too-large" : "bad-request",
                     status == 413 ? "Payload too large" : "Bad request", detail, res);
        res.status = status;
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
