#pragma once
// The browser viewer's files (web/) and the libraries it imports (three, cytoscape from npm),
// read into memory at start-up and served at `/`, `/assets/{name}` and `/vendor/{name}`.
// Only the files found at start-up are served: a name is a key of a map, never a path, so no
// request can reach another file.

#include <map>
#include <string>

#include "api/http.h"

namespace dismantle::api {

/// Where the viewer's files are.
struct WebAssetsConfig {
  std::string web_root;     ///< folder with index.html and the viewer's own .js/.css files
  std::string vendor_root;  ///< node_modules folder holding three and cytoscape
};

class WebAssets {
 public:
  /// Reads the files. Never fails: what is missing is listed by `problem()` and `/` then answers
  /// 503 with that list, while the API keeps working.
  static WebAssets Load(const WebAssetsConfig& config);

  /// Adds GET `/`, `/assets/{name}` and `/vendor/{name}` to `router`.
  void Register(Router& router) const;

  /// Empty when every file was found; otherwise what is missing and how to get it.
  const std::string& problem() const { return problem_; }
  size_t size() const { return files_.size(); }

 private:
  struct File {
    std::string content_type;
    std::string body;
    std::string etag;
  };
  HttpResponse Serve(const std::map<std::string, File>& files, const std::string& name,
                     const HttpRequest& req, const char* cache_control) const;

  std::map<std::string, File> files_;   ///< web/ files by name ("index.html", "viewer.js")
  std::map<std::string, File> vendor_;  ///< library files by their URL name
  std::string problem_;
};

}  // namespace dismantle::api
