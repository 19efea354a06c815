#pragma once
// What a request must carry before its body is read and a handler sees it:
//  - a Host this server serves (a page on another site that rebinds its DNS name to 127.0.0.1
//    sends its own name): 421 otherwise;
//  - on writes, no Origin but this server's own (a page on another site can POST to loopback
//    with the user's browser): 403;
//  - with tokens configured, `Authorization: Bearer <token>` whose scope allows the method
//    (read: GET and HEAD; write: everything): 401 without one, 403 for a read token's write;
//  - a body of the route's media type (JSON: application/json; meshes: model/obj, model/stl or
//    application/octet-stream), since the types an HTML form can send cross-site without asking
//    are none of these: 415.
// The viewer's files, /healthz, /readyz and /openapi.json need no token.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "api/http.h"
#include "api/tokens.h"

namespace dismantle::api {

struct AdmissionOptions {
  /// Host names (no port) the server answers to; empty: any. Compared case-insensitively.
  std::vector<std::string> allowed_hosts;
  /// With entries, every request outside the public paths needs a token.
  TokenSet tokens;
};

/// The verdict on one request.
struct AdmissionVerdict {
  /// Set when the request is refused: the answer to send instead of reading it.
  std::optional<HttpResponse> refusal;
  /// "token:<name>" for a request with a token, else "addr:<remote address>": what quotas and
  /// idempotency keys are kept per.
  std::string principal;
};

class Admission {
 public:
  explicit Admission(AdmissionOptions options);

  /// The verdict on a request's line and headers (names lower-case). `has_body` is true when
  /// the request carries a body (Content-Length > 0).
  AdmissionVerdict Check(const std::string& method, const std::string& path,
                         const std::multimap<std::string, std::string>& headers,
                         const std::string& remote_addr, bool has_body) const;

  bool requires_token() const { return !options_.tokens.empty(); }

 private:
  AdmissionOptions options_;
};

/// The default served names of a server bound to `bind_host`: localhost, 127.0.0.1 and ::1,
/// plus `bind_host` itself unless it is a wildcard (0.0.0.0, ::), plus `extra`. Empty (any
/// name) for a wildcard bind without `extra`: the names clients use are not known then.
std::vector<std::string> ServedHosts(const std::string& bind_host,
                                     const std::vector<std::string>& extra);

/// Whether `host` is a loopback address or localhost.
bool IsLoopbackHost(const std::string& host);

}  // namespace dismantle::api
