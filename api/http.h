#pragma once
// HTTP as plain data: the request a handler sees, the response it returns, and the route table.
// The server's adapter (server/http_server.cc, the only file that includes httplib) converts to
// and from these, so handlers are testable without a socket.

#include <cstddef>
#include <functional>
#include <map>
#include <regex>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/error.h"

namespace dismantle::api {

/// A request after routing.
struct HttpRequest {
  std::string method;               ///< "GET", "POST", ...
  std::string path;                 ///< without the query
  std::vector<std::string> params;  ///< path parameters, in pattern order
  std::multimap<std::string, std::string> query;
  std::multimap<std::string, std::string> headers;  ///< names lower-case
  std::string body;
  std::string remote_addr;
  /// Who sent it: "token:<name>" or "addr:<address>" (api/admission.h).
  std::string principal;
  /// True once the client has closed its connection (set by the server's adapter; empty in
  /// tests). Long handlers poll it (api/heavy_work.h) to stop work nobody will read.
  std::function<bool()> client_gone;

  /// First query value of `name`, or nullptr.
  const std::string* Query(const std::string& name) const;
  /// First header value of `name` (lower-case), or "".
  std::string Header(const std::string& name) const;
};

/// Writes one chunk of a streamed body; returns false once the client is gone.
using StreamWriter = std::function<bool(std::string_view chunk)>;

/// A response. With `stream` set, `body` is ignored and the adapter calls `stream` once on a
/// server thread; it writes chunks until it returns (the stream then ends).
struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  std::function<void(const StreamWriter& write)> stream;
};

/// A JSON response with `status`.
HttpResponse Json(int status, std::string body);

/// True when the request's If-None-Match names `etag` (a quoted tag), so the answer can be 304:
/// the header may list several tags or be `*`, and a weak `W/` tag matches (RFC 9110 13.1.2).
bool IfNoneMatch(const HttpRequest& req, const std::string& etag);
/// The 304 answer for `etag`: no body, no content type, the tag repeated.
HttpResponse NotModified(const std::string& etag);

/// The HTTP status of an error code (the one table of the project).
int HttpStatus(ErrorCode code);

/// At most this many entries of a problem's `errors`; the rest are counted in `errors_omitted`.
inline constexpr size_t kMaxListedErrors = 100;

/// An RFC 9457 problem+json response for `error`: type urn:dismantle:problem:<slug>, title,
/// status, detail and, for invalid input, errors [{pointer, detail}] (the first
/// kMaxListedErrors, with `errors_omitted` counting the others).
HttpResponse Problem(const Error& error);
/// A problem response with an explicit status, slug and detail (protocol-level errors: 405, 411,
/// 413, 415, 429...).
HttpResponse Problem(int status, const std::string& slug, const std::string& title,
                     const std::string& detail);
/// The problem document alone (a job's `error` field).
std::string ProblemJson(const Error& error);

using Handler = std::function<HttpResponse(const HttpRequest&)>;

/// One route: a method, an OpenAPI path template ("/v1/scenes/{id}") and its handler. The
/// template's {name} segments match one path segment each (no '/'); a template may end in a
/// literal suffix after a parameter ("/v1/jobs/{id}:cancel").
struct Route {
  std::string method;
  std::string path_template;
  Handler handler;
  std::string regex;  ///< derived from the template
};

/// The route table. Matching is by template, first match wins.
class Router {
 public:
  /// Adds a route. Aborts on a malformed template (a programming error).
  void Add(const std::string& method, const std::string& path_template, Handler handler);
  const std::vector<Route>& routes() const { return routes_; }

  /// Finds the route of `method` `path`; fills `params`. Returns nullptr if none; sets
  /// `*path_known` when the path matches some route of another method (for 405).
  const Route* Match(const std::string& method, const std::string& path,
                     std::vector<std::string>* params, bool* path_known) const;

 private:
  std::vector<Route> routes_;
  std::vector<std::regex> compiled_;
};

}  // namespace dismantle::api
