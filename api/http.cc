#include "api/http.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include <nlohmann/json.hpp>

#include "api/text.h"

namespace dismantle::api {

const std::string* HttpRequest::Query(const std::string& name) const {
  auto it = query.find(name);
  return it == query.end() ? nullptr : &it->second;
}

std::string HttpRequest::Header(const std::string& name) const {
  auto it = headers.find(name);
  return it == headers.end() ? std::string() : it->second;
}

HttpResponse Json(int status, std::string body) {
  HttpResponse r;
  r.status = status;
  r.body = std::move(body);
  return r;
}

bool IfNoneMatch(const HttpRequest& req, const std::string& etag) {
  const std::string header = req.Header("if-none-match");
  // Tags are quoted strings without commas, so a list splits at its commas.
  size_t start = 0;
  while (start < header.size()) {
    size_t end = header.find(',', start);
    if (end == std::string::npos) end = header.size();
    std::string_view tag(header.data() + start, end - start);
    while (!tag.empty() && (tag.front() == ' ' || tag.front() == '\t'))
      tag.remove_prefix(1);
    while (!tag.empty() && (tag.back() == ' ' || tag.back() == '\t'))
      tag.remove_suffix(1);
    if (tag.substr(0, 2) == "W/") tag.remove_prefix(2);
    if (tag == "*" || tag == etag) return true;
    start = end + 1;
  }
  return false;
}

HttpResponse NotModified(const std::string& etag) {
  HttpResponse r;
  r.status = 304;
  r.content_type.clear();
  r.headers.emplace_back("ETag", etag);
  return r;
}

int HttpStatus(ErrorCode code) {
  switch (code) {
    case ErrorCode::kInvalidArgument: return 422;
    case ErrorCode::kNotFound: return 404;
    case ErrorCode::kAlreadyExists:
    case ErrorCode::kFailedPrecondition: return 409;
    case ErrorCode::kResourceExhausted: return 429;
    case ErrorCode::kCancelled: return 409;
    case ErrorCode::kDeadlineExceeded: return 504;
    case ErrorCode::kUnimplemented: return 501;
    case ErrorCode::kUnavailable: return 503;
    case ErrorCode::kInsufficientStorage: return 507;
    case ErrorCode::kInternal: return 500;
  }
  return 500;
}

namespace {

struct Slug {
  const char* slug;
  const char* title;
};

Slug SlugOf(int status) {
  switch (status) {
    case 400: return {"bad-request", "Bad request"};
    case 404: return {"not-found", "Not found"};
    case 405: return {"method-not-allowed", "Method not allowed"};
    case 409: return {"conflict", "Conflict"};
    case 411: return {"length-required", "Length required"};
    case 413: return {"payload-too-large", "Payload too large"};
    case 415: return {"unsupported-media-type", "Unsupported media type"};
    case 422: return {"invalid-input", "Invalid input"};
    case 429: return {"too-many-requests", "Too many requests"};
    case 501: return {"not-implemented", "Not implemented"};
    case 503: return {"unavailable", "Service unavailable"};
    case 504: return {"timeout", "Timed out"};
    case 507: return {"insufficient-storage", "Insufficient storage"};
    default: return {"internal", "Internal server error"};
  }
}

nlohmann::json ProblemObject(int status, const std::string& slug, const std::string& title,
                             const std::string& detail) {
  return nlohmann::json{{"type", "urn:dismantle:problem:" + slug},
                        {"title", title},
                        {"status", status},
                        {"detail", detail}};
}

nlohmann::json ErrorObject(const Error& error) {
  const int status = HttpStatus(error.code);
  const Slug s = SlugOf(status);
  // Internal errors never carry library text to the client; the log has it.
  const std::string detail =
      status >= 500 && error.code == ErrorCode::kInternal ? "internal error" : error.message;
  nlohmann::json j = ProblemObject(status, s.slug, s.title, detail);
  if (!error.violations.empty()) {
    // A request of 300,000 unknown keys must not get a problem document of 14 MB back: the
    // first kMaxListedErrors are listed and the rest counted.
    nlohmann::json errors = nlohmann::json::array();
    const size_t listed = std::min(error.violations.size(), kMaxListedErrors);
    for (size_t i = 0; i < listed; ++i) {
      const FieldViolation& v = error.violations[i];
      errors.push_back({{"pointer", v.pointer}, {"detail", v.detail}});
    }
    j["errors"] = std::move(errors);
    if (error.violations.size() > listed) j["errors_omitted"] = error.violations.size() - listed;
  }
  return j;
}

}  // namespace

// Problem details may echo client bytes (a path, a syntax error's excerpt) that are not UTF-8:
// replace them instead of letting dump() throw.
std::string Dump(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string ProblemJson(const Error& error) {
  return Dump(ErrorObject(error));
}

HttpResponse Problem(const Error& error) {
  HttpResponse r;
  r.status = HttpStatus(error.code);
  r.content_type = "application/problem+json";
  r.body = Dump(ErrorObject(error));
  if (r.status == 429) r.headers.emplace_back("Retry-After", "5");
  return r;
}

HttpResponse Problem(int status, const std::string& slug, const std::string& title,
                     const std::string& detail) {
  HttpResponse r;
  r.status = status;
  r.content_type = "application/problem+json";
  r.body = Dump(ProblemObject(status, slug, title, detail));
  return r;
}

void Router::Add(const std::string& method, const std::string& path_template, Handler handler) {
  std::string regex = "^";
  for (size_t i = 0; i < path_template.size();) {
    const char c = path_template[i];
    if (c == '{') {
      const size_t close = path_template.find('}', i);
      if (close == std::string::npos) {
        std::fprintf(stderr, "malformed route template %s\n", path_template.c_str());
        std::abort();
      }
      regex += "([^/:]+)";
      i = close + 1;
    } else {
      if (std::string_view(".+*?()[]^$|\\").find(c) != std::string_view::npos) regex += '\\';
      regex += c;
      ++i;
    }
  }
  regex += "$";
  routes_.push_back(Route{method, path_template, std::move(handler), regex});
  compiled_.emplace_back(regex);
}

const Route* Router::Match(const std::string& method, const std::string& path,
                           std::vector<std::string>* params, bool* path_known) const {
  *path_known = false;
  std::smatch m;
  for (size_t i = 0; i < routes_.size(); ++i) {
    if (!std::regex_match(path, m, compiled_[i])) continue;
    if (routes_[i].method != method && !(method == "HEAD" && routes_[i].method == "GET")) {
      *path_known = true;
      continue;
    }
    // A segment that is not storable text names nothing (no id is such text): not found, on
    // either store, before a handler hands it to one (api/text.h).
    params->clear();
    for (size_t g = 1; g < m.size(); ++g) {
      if (!IsStorableText(m[g].str())) return nullptr;
      params->push_back(m[g].str());
    }
    return &routes_[i];
  }
  return nullptr;
}

}  // namespace dismantle::api
