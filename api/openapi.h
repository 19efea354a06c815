#pragma once
// The OpenAPI 3.1 document of the HTTP API (api/openapi.json), embedded at build time.

#include <string_view>

namespace dismantle::api {

/// The document's JSON text, as checked in.
std::string_view OpenApiDocument();

}  // namespace dismantle::api
