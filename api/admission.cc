#include "api/admission.h"

#include <algorithm>
#include <cctype>
#include <string_view>

namespace dismantle::api {

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) {
    return static_cast<char>(std::tolower(c));
  });
  return s;
}

std::string Trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t");
  if (a == std::string::npos) return "";
  const size_t b = s.find_last_not_of(" \t");
  return s.substr(a, b - a + 1);
}

const std::string* HeaderOf(const std::multimap<std::string, std::string>& headers,
                            const std::string& name) {
  auto it = headers.find(name);
  return it == headers.end() ? nullptr : &it->second;
}

// The name of a Host value or an authority: "[::1]:8080" -> "::1", "Example.org:80" ->
// "example.org".
std::string HostName(const std::string& authority) {
  std::string a = Lower(Trim(authority));
  if (!a.empty() && a.front() == '[') {
    const size_t close = a.find(']');
    return close == std::string::npos ? a : a.substr(1, close - 1);
  }
  const size_t colon = a.find(':');
  // More than one colon: a bare IPv6 address without a port.
  if (colon != std::string::npos && a.find(':', colon + 1) == std::string::npos) {
    return a.substr(0, colon);
  }
  return a;
}

// Paths anyone may read: the viewer's files, liveness and readiness, the API description.
bool IsPublic(const std::string& method, const std::string& path) {
  if (method != "GET" && method != "HEAD") return false;
  return path == "/" || path == "/healthz" || path == "/readyz" || path == "/openapi.json" ||
         path.rfind("/assets/", 0) == 0 || path.rfind("/vendor/", 0) == 0;
}

bool IsRead(const std::string& method) {
  return method == "GET" || method == "HEAD" || method == "OPTIONS";
}

// What a read token may do: read, and ask a stored graph questions (POST
// /v1/graphs/{id}/queries stores nothing; it is a POST only for its JSON body).
bool ReadScopeAllows(const std::string& method, const std::string& path) {
  if (IsRead(method)) return true;
  constexpr std::string_view kGraphs = "/v1/graphs/", kQueries = "/queries";
  if (method != "POST" || path.size() <= kGraphs.size() + kQueries.size()) return false;
  if (path.compare(0, kGraphs.size(), kGraphs) != 0) return false;
  if (path.compare(path.size() - kQueries.size(), kQueries.size(), kQueries) != 0) return false;
  const std::string id =
      path.substr(kGraphs.size(), path.size() - kGraphs.size() - kQueries.size());
  return id.find('/') == std::string::npos;
}

HttpResponse Refuse(int status, const std::string& slug, const std::string& title,
                    const std::string& detail) {
  HttpResponse r = Problem(status, slug, title, detail);
  if (status == 401) r.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"dismantle\"");
  return r;
}

}  // namespace

bool IsLoopbackHost(const std::string& host) {
  const std::string h = HostName(host);
  return h == "localhost" || h == "::1" || h.rfind("127.", 0) == 0 || h == "::ffff:127.0.0.1";
}

std::vector<std::string> ServedHosts(const std::string& bind_host,
                                     const std::vector<std::string>& extra) {
  const std::string bind = HostName(bind_host);
  const bool wildcard = bind == "0.0.0.0" || bind == "::" || bind.empty();
  if (wildcard && extra.empty()) return {};
  std::vector<std::string> hosts = {"localhost", "127.0.0.1", "::1"};
  if (!wildcard) hosts.push_back(bind);
  for (const std::string& e : extra)
    hosts.push_back(HostName(e));
  return hosts;
}

Admission::Admission(AdmissionOptions options) : options_(std::move(options)) {
  for (std::string& h : options_.allowed_hosts)
    h = HostName(h);
}

AdmissionVerdict Admission::Check(const std::string& method, const std::string& path,
                                  const std::multimap<std::string, std::string>& headers,
                                  const std::string& remote_addr, bool has_body) const {
  AdmissionVerdict verdict;
  verdict.principal = "addr:" + remote_addr;
  const std::string* host = HeaderOf(headers, "host");
  if (!options_.allowed_hosts.empty() && host != nullptr) {
    const std::string name = HostName(*host);
    if (std::find(options_.allowed_hosts.begin(), options_.allowed_hosts.end(), name) ==
        options_.allowed_hosts.end()) {
      verdict.refusal = Refuse(421, "misdirected-request", "Misdirected request",
                               "this server does not answer to the host name \"" + name +
                                   "\" (Host header); serve it with --allowed-host " + name);
      return verdict;
    }
  }
  if (!IsRead(method)) {
    if (const std::string* origin = HeaderOf(headers, "origin")) {
      // Same origin: scheme://authority where the authority is the request's Host.
      const std::string o = Lower(Trim(*origin));
      const size_t sep = o.find("://");
      const bool same = host != nullptr && sep != std::string::npos &&
                        (o.compare(0, sep, "http") == 0 || o.compare(0, sep, "https") == 0) &&
                        o.substr(sep + 3) == Lower(Trim(*host));
      if (!same) {
        verdict.refusal =
            Refuse(403, "cross-origin", "Cross-origin write",
                   "a " + method + " from the page at " + *origin +
                       " is refused (Origin header): only the viewer this server serves may write");
        return verdict;
      }
    }
  }
  if (!options_.tokens.empty() && !IsPublic(method, path)) {
    const std::string* auth = HeaderOf(headers, "authorization");
    std::string token;
    if (auth != nullptr) {
      const std::string value = Trim(*auth);
      if (value.size() > 7 && Lower(value.substr(0, 7)) == "bearer ") token = Trim(value.substr(7));
    }
    if (token.empty()) {
      verdict.refusal =
          Refuse(401, "unauthorized", "Unauthorized",
                 auth == nullptr ? "this server needs a token: Authorization: Bearer <token>"
                                 : "the Authorization header is not \"Bearer <token>\"");
      return verdict;
    }
    const std::optional<TokenEntry> entry = options_.tokens.Find(token);
    if (!entry) {
      verdict.refusal =
          Refuse(401, "unauthorized", "Unauthorized", "the token is not one of this server's");
      return verdict;
    }
    if (entry->scope == TokenScope::kRead && !ReadScopeAllows(method, path)) {
      verdict.refusal = Refuse(403, "forbidden", "Forbidden",
                               "the token " + entry->name + " has the read scope; a " + method +
                                   " needs a token with the write scope");
      return verdict;
    }
    verdict.principal = "token:" + entry->name;
  }
  if (has_body) {
    const std::string* type = HeaderOf(headers, "content-type");
    std::string media = type == nullptr ? "" : Lower(Trim(type->substr(0, type->find(';'))));
    const bool mesh = path == "/v1/meshes";
    const bool ok =
        mesh ? (media == "model/obj" || media == "model/stl" || media == "application/octet-stream")
             : media == "application/json";
    if (!ok) {
      const std::string wanted =
          mesh ? "model/obj, model/stl or application/octet-stream" : "application/json";
      verdict.refusal = Refuse(
          415, "unsupported-media-type", "Unsupported media type",
          "the body of " + method + " " + path + " must be sent with Content-Type: " + wanted +
              (type == nullptr ? " (the request has none)" : " (it was " + *type + ")") +
              (mesh ? "" : "; with curl: -H 'Content-Type: application/json' --data-binary @file"));
      return verdict;
    }
  }
  return verdict;
}

}  // namespace dismantle::api
