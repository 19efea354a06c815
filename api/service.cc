#include "api/service.h"

#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <ctime>
#include <map>
#include <memory>
#include <set>
#include <thread>
#include <type_traits>
#include <unordered_map>
#include <variant>

#include <nlohmann/json.hpp>

#include "api/json_parse.h"
#include "api/motion_job.h"
#include "api/openapi.h"
#include "api/scene_json.h"
#include "api/text.h"
#include "core/geometry/contact_graph.h"
#include "core/graph/graph_queries.h"
#include "core/graph/layered_layout.h"
#include "core/scene/mesh.h"

namespace dismantle::api {

using nlohmann::json;

namespace {

constexpr int kDefaultPageSize = 50;
constexpr int kMaxPageSize = 1000;
// A constrained sequence listing scans at most this many ranks per page.
constexpr uint64_t kMaxConstrainedScan = 200000;
// A constrained page stops scanning after this long too (the token resumes the scan): 200,000
// ranks took 5.8 s on a large graph.
constexpr double kConstrainedPageSeconds = 0.25;
// Contact graph answers kept in memory (each at most 2,016 pairs).
constexpr size_t kContactAnswersKept = 32;

std::string Rfc3339(int64_t ms) {
  if (ms <= 0) return "";
  const std::time_t seconds = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&seconds, &tm);
  char buf[128];  // room for any int fields: -Wformat-truncation counts them
  std::snprintf(buf, sizeof(buf), "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<int>(ms % 1000));
  return buf;
}

json TimeOrNull(int64_t ms) {
  return ms > 0 ? json(Rfc3339(ms)) : json(nullptr);
}

// "0x1f" (hex) or "31" (decimal).
std::optional<uint64_t> ParseMaskText(const std::string& text) {
  if (text.empty() || text.size() > 20) return std::nullopt;
  const bool hex = text.size() > 2 && text[0] == '0' && (text[1] == 'x' || text[1] == 'X');
  const std::string digits = hex ? text.substr(2) : text;
  if (digits.empty() || (hex && digits.size() > 16)) return std::nullopt;
  uint64_t value = 0;
  for (char c : digits) {
    int d;
    if (c >= '0' && c <= '9') {
      d = c - '0';
    } else if (hex && c >= 'a' && c <= 'f') {
      d = c - 'a' + 10;
    } else if (hex && c >= 'A' && c <= 'F') {
      d = c - 'A' + 10;
    } else {
      return std::nullopt;
    }
    if (hex) {
      value = value * 16 + static_cast<uint64_t>(d);
    } else {
      if (value > (UINT64_MAX - static_cast<uint64_t>(d)) / 10) return std::nullopt;
      value = value * 10 + static_cast<uint64_t>(d);
    }
  }
  return value;
}

HttpResponse BadParameter(const std::string& name, const std::string& detail) {
  return Problem(400, "bad-request", "Bad request", "query parameter " + name + ": " + detail);
}

HttpResponse JsonError(const Error& error) {
  // Text that is not a JSON document at all is a 400; a document with bad values is a 422.
  if (IsJsonSyntaxError(error)) {
    HttpResponse r = Problem(400, "bad-request", "Bad request", error.violations[0].detail);
    return r;
  }
  return Problem(error);
}

HttpResponse FieldError(const std::string& pointer, const std::string& detail) {
  return Problem(Error{ErrorCode::kInvalidArgument, pointer + ": " + detail, {{pointer, detail}}});
}

HttpResponse NotFound(const std::string& what) {
  return Problem(404, "not-found", "Not found", what);
}

// page_size and page_token of a listing.
struct PageParams {
  int size = kDefaultPageSize;
  std::string token;
};

std::optional<HttpResponse> ReadPage(const HttpRequest& req, PageParams* page) {
  if (const std::string* s = req.Query("page_size")) {
    auto v = ParseMaskText(*s);
    if (!v || s->rfind("0x", 0) == 0 || *v < 1 || *v > static_cast<uint64_t>(kMaxPageSize)) {
      return BadParameter("page_size", "must be an integer from 1 to 1000");
    }
    page->size = static_cast<int>(*v);
  }
  if (const std::string* t = req.Query("page_token")) page->token = *t;
  return std::nullopt;
}

json JobToJson(const db::JobRecord& job) {
  auto doc = [](const std::string& text) -> json {
    if (text.empty()) return nullptr;
    return json::parse(text, nullptr, false);
  };
  json j{{"id", job.id},
         {"kind", job.kind},
         {"scene", job.scene_id},
         {"state", db::JobStateName(job.state)},
         {"progress", doc(job.progress_json)},
         {"summary", doc(job.summary_json)},
         {"graph", job.graph_id.empty() ? json(nullptr) : json(job.graph_id)},
         {"error", doc(job.error_json)},
         {"attempts", job.attempts},
         {"request", doc(job.request_json)},
         {"created_at", TimeOrNull(job.created_at_ms)},
         {"started_at", TimeOrNull(job.started_at_ms)},
         {"finished_at", TimeOrNull(job.finished_at_ms)}};
  // A plan's graph is a resource of its own; the other goals' answers come inline.
  if (job.kind != "plan" || !job.result_json.empty()) j["result"] = doc(job.result_json);
  json links{{"self", "/v1/jobs/" + job.id},
             {"events", "/v1/jobs/" + job.id + "/events"},
             {"scene", "/v1/scenes/" + job.scene_id}};
  if (!job.graph_id.empty()) links["graph"] = "/v1/graphs/" + job.graph_id;
  j["links"] = std::move(links);
  return j;
}

json MeshToJson(const db::MeshRecord& mesh, int64_t vertices) {
  json j{{"id", mesh.id},
         {"format", mesh.format},
         {"triangles", mesh.triangles},
         {"volume", mesh.volume},
         {"watertight", mesh.watertight},
         {"created_at", Rfc3339(mesh.created_at_ms)}};
  if (vertices >= 0) j["vertices"] = vertices;
  return j;
}

// The scene document returned to clients: the stored normalised scene plus id and time.
std::string SceneResponse(const db::SceneRecord& scene) {
  json j = json::parse(scene.json);
  j["id"] = scene.id;
  j["created_at"] = Rfc3339(scene.created_at_ms);
  return j.dump();
}

}  // namespace

MeshResolver StoreMeshResolver(db::Store& store) {
  // One scene names a mesh as often as it likes (64 parts of 64 bodies): each mesh is read and
  // parsed once per resolver, that is once per scene, and shared by every reference.
  auto parsed_once = std::make_shared<std::map<std::string, std::shared_ptr<const TriangleMesh>>>();
  return [&store, parsed_once](const MeshRef& ref) -> Result<std::shared_ptr<const TriangleMesh>> {
    if (ref.kind == MeshRef::Kind::kId) {
      auto it = parsed_once->find(ref.value);
      if (it != parsed_once->end()) return it->second;
    }
    if (ref.kind == MeshRef::Kind::kFile) {
      return FailField(ref.pointer,
                       "the server does not read files; upload the mesh to /v1/meshes and "
                       "refer to it with \"mesh\": \"<id>\"");
    }
    auto mesh = store.GetMesh(ref.value);
    if (!mesh) {
      if (mesh.error().code == ErrorCode::kNotFound) {
        return FailField(ref.pointer, "no mesh with id " + ref.value + " (upload it first)");
      }
      return tl::unexpected(mesh.error());
    }
    auto parsed = ParseMesh(mesh->data, mesh->format);
    if (!parsed) return FailField(ref.pointer, "stored mesh does not parse");
    auto shared = std::make_shared<const TriangleMesh>(std::move(*parsed));
    parsed_once->emplace(ref.value, shared);
    return shared;
  };
}

Result<Scene> ParseStoredScene(db::Store& store, const std::string& json_text) {
  return ParseScene(json_text, StoreMeshResolver(store), {}, /*stored=*/true);
}

// A stored graph ready for queries: nodes, layout, sequence counts and the body ids.
struct Service::LoadedGraph {
  db::GraphRecord record;  // summary only: nodes live in `graph`
  DisassemblyGraph graph;
  std::unordered_map<uint64_t, NodePosition> layout;
  std::unique_ptr<SequenceCounter> counter;
  std::vector<int> body_ids;        // body index -> id
  std::vector<uint64_t> in_layers;  // node masks by (layer, order)

  json Ids(uint64_t mask) const {
    json ids = json::array();
    for (uint64_t rest = mask; rest != 0; rest &= rest - 1)
      ids.push_back(body_ids[static_cast<size_t>(__builtin_ctzll(rest))]);
    return ids;
  }
  json IdsOf(const Sequence& sequence) const {
    json ids = json::array();
    for (int index : sequence)
      ids.push_back(body_ids[static_cast<size_t>(index)]);
    return ids;
  }
  json Node(uint64_t mask) const {
    const NodePosition& p = layout.at(mask);
    return json{{"mask", MaskHex(mask)},
                {"bodies", Ids(mask)},
                {"level", p.layer},
                {"decided_by", DecisionName(graph.Find(mask)->decided_by)},
                {"terminal", DisassemblyGraph::IsTerminal(mask)},
                {"x", p.x},
                {"y", p.y}};
  }
  int IndexOfId(int id) const {
    for (size_t i = 0; i < body_ids.size(); ++i)
      if (body_ids[i] == id) return static_cast<int>(i);
    return -1;
  }
};

Service::Service(db::Store& store, JobControl& jobs, ServiceLimits limits, Metrics& metrics,
                 GeometryCache* geometry)
    : store_(store),
      jobs_(jobs),
      limits_(std::move(limits)),
      metrics_(metrics),
      geometry_(geometry),
      heavy_(limits_.heavy) {}

Service::~Service() = default;

void Service::Register(Router& router) {
  auto bind = [this](HttpResponse (Service::*fn)(const HttpRequest&)) {
    return [this, fn](const HttpRequest& req) {
      return (this->*fn)(req);
    };
  };
  router.Add("POST", "/v1/meshes", bind(&Service::PostMesh));
  router.Add("GET", "/v1/meshes/{id}", bind(&Service::GetMesh));
  router.Add("GET", "/v1/meshes/{id}/data", bind(&Service::GetMeshData));
  router.Add("DELETE", "/v1/meshes/{id}", bind(&Service::DeleteMesh));
  router.Add("POST", "/v1/scenes", bind(&Service::PostScene));
  router.Add("GET", "/v1/scenes", bind(&Service::ListScenes));
  router.Add("GET", "/v1/scenes/{id}", bind(&Service::GetScene));
  router.Add("DELETE", "/v1/scenes/{id}", bind(&Service::DeleteScene));
  router.Add("GET", "/v1/scenes/{id}/contacts", bind(&Service::GetContacts));
  router.Add("POST", "/v1/scenes/{id}/demonstrations", bind(&Service::PostDemonstration));
  router.Add("GET", "/v1/scenes/{id}/demonstrations", bind(&Service::ListDemonstrations));
  router.Add("POST", "/v1/scenes/{id}/plans", bind(&Service::PostPlan));
  router.Add("GET", "/v1/jobs", bind(&Service::ListJobs));
  router.Add("GET", "/v1/jobs/{id}", bind(&Service::GetJob));
  router.Add("POST", "/v1/jobs/{id}:cancel", bind(&Service::CancelJob));
  router.Add("GET", "/v1/jobs/{id}/events", bind(&Service::JobEvents));
  router.Add("GET", "/v1/graphs/{id}", bind(&Service::GetGraph));
  router.Add("GET", "/v1/graphs/{id}/nodes", bind(&Service::ListNodes));
  router.Add("GET", "/v1/graphs/{id}/nodes/{mask}", bind(&Service::GetNode));
  router.Add("GET", "/v1/graphs/{id}/sequences", bind(&Service::ListSequences));
  router.Add("POST", "/v1/graphs/{id}/queries", bind(&Service::PostQuery));
  router.Add("POST", "/v1/graphs/{id}/motions", bind(&Service::PostMotion));
  router.Add("GET", "/v1/graphs/{id}/motions", bind(&Service::ListMotions));
  router.Add("GET", "/healthz", bind(&Service::Healthz));
  router.Add("GET", "/readyz", bind(&Service::Readyz));
  router.Add("GET", "/metrics", bind(&Service::MetricsText));
  router.Add("GET", "/openapi.json", bind(&Service::OpenApi));
}

// --- meshes ---------------------------------------------------------------------------------

HttpResponse Service::PostMesh(const HttpRequest& req) {
  std::string format;
  if (const std::string* f = req.Query("format")) {
    if (*f != "obj" && *f != "stl") return BadParameter("format", "must be obj or stl");
    format = *f;
  } else {
    const std::string type = req.Header("content-type");
    if (type.rfind("model/obj", 0) == 0) format = "obj";
    if (type.rfind("model/stl", 0) == 0) format = "stl";
  }
  if (req.body.size() > limits_.max_mesh_bytes) {
    return Problem(413, "payload-too-large", "Payload too large",
                   "a mesh is at most " + std::to_string(limits_.max_mesh_bytes) + " bytes");
  }
  // The triangle limit holds while parsing: a 32 MB face of 16.7M references stops at once.
  MeshLimits mesh_limits;
  mesh_limits.max_triangles = limits_.scene.max_triangles_per_mesh;
  auto mesh = ParseMesh(req.body, format, mesh_limits);
  if (!mesh) {
    Error e = mesh.error();
    if (e.violations.empty()) e.violations.push_back({"", e.message});
    e.code = ErrorCode::kInvalidArgument;
    return Problem(e);
  }
  if (static_cast<int64_t>(mesh->triangles.size()) > limits_.scene.max_triangles_per_mesh) {
    return FieldError("", "a mesh has at most " +
                              std::to_string(limits_.scene.max_triangles_per_mesh) + " triangles");
  }
  auto report = AnalyzeMesh(*mesh);
  if (!report) return Problem(report.error());
  db::MeshRecord record;
  record.id = db::Sha256Hex(req.body);
  if (format.empty()) {
    // Sniffed: say which one it was, as ParseMesh decided.
    format = ParseObj(req.body, mesh_limits) ? "obj" : "stl";
  }
  record.format = format;
  record.data = req.body;
  record.triangles = report->triangles;
  record.volume = report->signed_volume;
  record.watertight = report->watertight;
  record.created_at_ms = db::NowMs();
  if (auto full = NoRoomFor(record.data.size())) return *full;
  auto added = store_.PutMesh(record);
  if (!added) return Problem(added.error());
  auto stored = store_.GetMesh(record.id);
  if (!stored) return Problem(stored.error());
  HttpResponse r = Json(*added ? 201 : 200,
                        MeshToJson(*stored, static_cast<int64_t>(mesh->vertices.size())).dump());
  r.headers.emplace_back("Location", "/v1/meshes/" + record.id);
  return r;
}

HttpResponse Service::GetMesh(const HttpRequest& req) {
  auto mesh = store_.GetMesh(req.params[0]);
  if (!mesh) return Problem(mesh.error());
  return Json(200, MeshToJson(*mesh, -1).dump());
}

HttpResponse Service::DeleteMesh(const HttpRequest& req) {
  auto deleted = store_.DeleteMesh(req.params[0]);
  if (!deleted) return Problem(deleted.error());
  HttpResponse r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

HttpResponse Service::GetMeshData(const HttpRequest& req) {
  auto mesh = store_.GetMesh(req.params[0]);
  if (!mesh) return Problem(mesh.error());
  HttpResponse r;
  r.content_type = mesh->format == "obj" ? "model/obj" : "model/stl";
  r.body = mesh->data;
  r.headers.emplace_back("ETag", "\"" + mesh->id + "\"");
  r.headers.emplace_back("Cache-Control", "public, max-age=31536000, immutable");
  return r;
}

// --- scenes ---------------------------------------------------------------------------------

namespace {

// The stored meshes a scene names, each once.
std::vector<std::string> NamedMeshes(const Scene& scene) {
  std::set<std::string> ids;
  auto add = [&](const auto& shape) {
    if constexpr (std::is_same_v<std::decay_t<decltype(shape)>, MeshShape>) {
      if (!shape.mesh_id.empty()) ids.insert(shape.mesh_id);
    }
  };
  for (const Body& body : scene.bodies) {
    std::visit(
        [&](const auto& shape) {
          if constexpr (std::is_same_v<std::decay_t<decltype(shape)>, CompoundShape>) {
            for (const CompoundPart& part : shape.parts)
              std::visit(add, part.shape);
          } else {
            add(shape);
          }
        },
        body.shape);
  }
  return {ids.begin(), ids.end()};
}

}  // namespace

HttpResponse Service::PostScene(const HttpRequest& req) {
  auto scene = ParseScene(req.body, StoreMeshResolver(store_), limits_.scene);
  if (!scene) return JsonError(scene.error());
  if (static_cast<int>(scene->demonstrations.size()) > limits_.max_demonstrations) {
    return FieldError("/demonstrations", "at most " + std::to_string(limits_.max_demonstrations) +
                                             " demonstrations per scene");
  }
  db::SceneRecord record;
  record.id = db::NewId();
  record.name = scene->name;
  record.bodies = static_cast<int>(scene->bodies.size());
  record.json = SceneToJson(*scene);
  record.created_at_ms = db::NowMs();
  record.mesh_ids = NamedMeshes(*scene);
  if (auto full = NoRoomFor(record.json.size())) return *full;
  auto put = store_.PutScene(record);
  if (!put) return Problem(put.error());
  // Demonstrations given inside the scene become stored demonstrations, in order.
  for (const std::vector<int>& order : scene->demonstrations) {
    db::DemonstrationRecord demo;
    demo.id = db::NewId();
    demo.scene_id = record.id;
    demo.order = order;
    demo.created_at_ms = db::NowMs();
    auto ok = store_.PutDemonstration(demo);
    if (!ok) return Problem(ok.error());
  }
  HttpResponse r = Json(201, SceneResponse(record));
  r.headers.emplace_back("Location", "/v1/scenes/" + record.id);
  return r;
}

HttpResponse Service::ListScenes(const HttpRequest& req) {
  PageParams page;
  if (auto bad = ReadPage(req, &page)) return *bad;
  auto list = store_.ListScenes(page.size, page.token);
  if (!list) {
    if (list.error().code == ErrorCode::kInvalidArgument) {
      return BadParameter("page_token", "not a token of this listing");
    }
    return Problem(list.error());
  }
  json items = json::array();
  for (const db::SceneRecord& s : list->items) {
    items.push_back({{"id", s.id},
                     {"name", s.name},
                     {"bodies", s.bodies},
                     {"created_at", Rfc3339(s.created_at_ms)}});
  }
  json j{{"items", items}};
  if (!list->next_page_token.empty()) j["next_page_token"] = list->next_page_token;
  return Json(200, j.dump());
}

HttpResponse Service::GetScene(const HttpRequest& req) {
  auto scene = store_.GetScene(req.params[0]);
  if (!scene) return Problem(scene.error());
  HttpResponse r = Json(200, SceneResponse(*scene));
  r.headers.emplace_back("ETag", "\"" + scene->id + "\"");
  return r;
}

HttpResponse Service::DeleteScene(const HttpRequest& req) {
  // No graph of the scene is being loaded meanwhile: one read before the delete would be
  // cached after the eviction below and outlive its scene.
  std::lock_guard<std::mutex> loading(load_mu_);
  auto done = store_.DeleteScene(req.params[0]);
  if (!done) return Problem(done.error());
  {
    // Graphs of the scene are gone: drop them from the cache.
    std::lock_guard<std::mutex> lock(cache_mu_);
    cache_.remove_if([&](const std::shared_ptr<const LoadedGraph>& g) {
      return g->record.scene_id == req.params[0];
    });
  }
  // So is its prepared geometry (the stored rows went with the scene's row).
  if (geometry_ != nullptr) geometry_->Evict(req.params[0]);
  {
    std::lock_guard<std::mutex> lock(contacts_mu_);
    contacts_.remove_if([&](const auto& entry) {
      return entry.first == req.params[0];
    });
  }
  HttpResponse r;
  r.status = 204;
  r.content_type.clear();
  return r;
}

HttpResponse Service::GetContacts(const HttpRequest& req) {
  const std::string etag = "\"contacts-" + req.params[0] + "\"";
  auto record = store_.GetScene(req.params[0]);
  if (!record) return Problem(record.error());
  // A scene never changes, so neither does its contact graph: let clients keep it (answered
  // before the scene's meshes are parsed), and keep the last few answers here.
  if (IfNoneMatch(req, etag)) return NotModified(etag);
  auto answer = [&](std::shared_ptr<const std::string> body) {
    HttpResponse r = Json(200, *body);
    r.headers.emplace_back("ETag", etag);
    return r;
  };
  {
    std::lock_guard<std::mutex> lock(contacts_mu_);
    for (auto it = contacts_.begin(); it != contacts_.end(); ++it) {
      if (it->first != req.params[0]) continue;
      contacts_.splice(contacts_.begin(), contacts_, it);
      return answer(it->second);
    }
  }
  // Computed here, on the HTTP thread: bounded in number, time, and by the client's presence.
  std::optional<HeavyWork::Ticket> ticket = heavy_.Begin(req.client_gone);
  if (!ticket) {
    HttpResponse r = Problem(503, "busy", "Busy",
                             std::to_string(limits_.heavy.max_concurrent) +
                                 " contact graphs are being computed, the most at once "
                                 "(--max-heavy-requests); retry in a moment");
    r.headers.emplace_back("Retry-After", "1");
    return r;
  }
  auto scene = ParseStoredScene(store_, record->json);
  if (!scene) return Problem(scene.error());
  auto graph = BuildContactGraph(*scene, {}, ticket->token());
  if (!graph && (graph.error().code == ErrorCode::kDeadlineExceeded ||
                 graph.error().code == ErrorCode::kCancelled)) {
    char limit[32];
    std::snprintf(limit, sizeof(limit), "%g", limits_.heavy.time_limit_s);
    return Problem(503, "request-time-limit", "Request time limit",
                   graph.error().code == ErrorCode::kCancelled
                       ? std::string("the client left; the contact graph was not finished")
                       : "the contact graph of this scene takes longer than the " +
                             std::string(limit) +
                             " s a request may compute (--request-time-limit); a plan "
                             "computes it under its own time limit");
  }
  if (!graph) return Problem(graph.error());
  const auto ids = [&](uint64_t mask) {
    json out = json::array();
    for (size_t i = 0; i < scene->bodies.size(); ++i)
      if (mask >> i & 1u) out.push_back(scene->bodies[i].id);
    return out;
  };
  json pairs = json::array();
  for (const ContactPair& pair : graph->pairs) {
    const Eigen::Vector3d mid = 0.5 * (pair.p_Wa + pair.p_Wb);
    pairs.push_back({{"a", scene->bodies[pair.a].id},
                     {"b", scene->bodies[pair.b].id},
                     {"distance", pair.distance},
                     {"point", {mid.x(), mid.y(), mid.z()}}});
  }
  json clusters = json::array();
  for (uint64_t cluster : Clusters(*graph, scene->MovableMask()))
    clusters.push_back(ids(cluster));
  const json out = {{"scene", req.params[0]},
                    {"pairs", std::move(pairs)},
                    {"on_ground", ids(graph->on_ground)},
                    {"clusters", std::move(clusters)}};
  auto body = std::make_shared<const std::string>(out.dump());
  {
    std::lock_guard<std::mutex> lock(contacts_mu_);
    contacts_.emplace_front(req.params[0], body);
    if (contacts_.size() > kContactAnswersKept) contacts_.pop_back();
  }
  return answer(body);
}

std::optional<HttpResponse> Service::NoRoomFor(size_t bytes) {
  auto room = store_.AvailableBytes();
  if (!room) return std::nullopt;  // unknown: let the write itself say
  // The row, its index entries and the WAL's copy, with a margin for the jobs' writes.
  const int64_t needed = 3 * static_cast<int64_t>(bytes) + limits_.storage_reserve_bytes;
  if (*room >= needed) return std::nullopt;
  return Problem(Error{ErrorCode::kInsufficientStorage,
                       "the store has room for " + std::to_string(*room / 1024) +
                           " KiB more; this write needs about " + std::to_string(needed / 1024) +
                           " KiB and keeps --storage-reserve free for jobs' results (the disk's "
                           "free space, or --max-db-size); nothing was stored",
                       {}});
}

Result<Scene> Service::LoadScene(const std::string& id) {
  auto record = store_.GetScene(id);
  if (!record) return tl::unexpected(record.error());
  return ParseStoredScene(store_, record->json);
}

HttpResponse Service::PostDemonstration(const HttpRequest& req) {
  auto record = store_.GetScene(req.params[0]);
  if (!record) return Problem(record.error());
  auto parsed = ParseJson(req.body);
  if (!parsed) return JsonError(parsed.error());
  const json& j = *parsed;
  if (!j.is_object()) return FieldError("", "a demonstration is an object {\"order\": [ids]}");
  std::vector<FieldViolation> bad;
  for (const auto& [key, value] : j.items()) {
    if (key != "order") bad.push_back({"/" + EscapePointerToken(key), "unknown field"});
  }
  const json* order = j.contains("order") ? &j["order"] : nullptr;
  if (order == nullptr) {
    bad.push_back({"/order", "required: body ids in assembly order"});
  } else if (!order->is_array() || order->empty()) {
    bad.push_back({"/order", "must be a non-empty array of body ids"});
  }
  if (!bad.empty())
    return Problem(Error{ErrorCode::kInvalidArgument, "invalid demonstration", bad});
  auto scene = ParseStoredScene(store_, record->json);
  if (!scene) return Problem(scene.error());
  std::vector<int> ids;
  for (size_t k = 0; k < order->size(); ++k) {
    const json& v = (*order)[k];
    if (!v.is_number_integer()) {
      bad.push_back({"/order/" + std::to_string(k), "must be an integer body id"});
      continue;
    }
    const int64_t id = v.get<int64_t>();
    if (id < INT32_MIN || id > INT32_MAX) {
      bad.push_back({"/order/" + std::to_string(k), "no body with id " + std::to_string(id)});
      continue;
    }
    ids.push_back(static_cast<int>(id));
  }
  if (bad.empty()) {
    auto indices = DemonstrationIndices(*scene, {ids}, "/order");
    if (!indices) {
      // "/order/0/k" -> "/order/k": there is one demonstration.
      for (FieldViolation v : indices.error().violations) {
        v.pointer = "/order" + v.pointer.substr(std::string("/order/0").size());
        bad.push_back(v);
      }
    }
  }
  if (!bad.empty())
    return Problem(Error{ErrorCode::kInvalidArgument, "invalid demonstration", bad});
  auto existing = store_.ListDemonstrations(record->id);
  if (!existing) return Problem(existing.error());
  if (static_cast<int>(existing->size()) >= limits_.max_demonstrations) {
    return FieldError("/order", "the scene already has " + std::to_string(existing->size()) +
                                    " demonstrations (the limit)");
  }
  db::DemonstrationRecord demo;
  demo.id = db::NewId();
  demo.scene_id = record->id;
  demo.order = ids;
  demo.created_at_ms = db::NowMs();
  auto ok = store_.PutDemonstration(demo);
  if (!ok) return Problem(ok.error());
  HttpResponse r = Json(201, json{{"id", demo.id},
                                  {"scene", demo.scene_id},
                                  {"order", demo.order},
                                  {"created_at", Rfc3339(demo.created_at_ms)}}
                                 .dump());
  r.headers.emplace_back("Location", "/v1/scenes/" + record->id + "/demonstrations");
  return r;
}

HttpResponse Service::ListDemonstrations(const HttpRequest& req) {
  auto record = store_.GetScene(req.params[0]);
  if (!record) return Problem(record.error());
  auto demos = store_.ListDemonstrations(record->id);
  if (!demos) return Problem(demos.error());
  json items = json::array();
  for (const db::DemonstrationRecord& d : *demos) {
    items.push_back({{"id", d.id},
                     {"scene", d.scene_id},
                     {"order", d.order},
                     {"created_at", Rfc3339(d.created_at_ms)}});
  }
  return Json(200, json{{"items", items}}.dump());
}

// --- jobs -----------------------------------------------------------------------------------

// Queues `job` (kind, scene, graph and request set by the caller) with the request's
// Idempotency-Key: 202 with the job, the existing job for a repeated key and request, 422 for a
// key reused with another request, 429 when the queue is full.
HttpResponse Service::Accept(db::JobRecord job, const HttpRequest& req) {
  const std::string key = req.Header("idempotency-key");
  if (key.size() > 200) {
    return Problem(400, "bad-request", "Bad request", "Idempotency-Key: at most 200 characters");
  }
  if (!IsPrintableAscii(key)) {
    return Problem(400, "bad-request", "Bad request",
                   "Idempotency-Key: printable ASCII only (an RFC 8941 String)");
  }
  job.id = db::NewId();
  job.owner = req.principal;
  // A key is the client's own: two clients (or one client on two scenes) never share one.
  if (!key.empty()) {
    job.idempotency_key =
        req.principal + "\n" + (job.kind == "plan" ? job.scene_id : job.graph_id) + "\n" + key;
  }
  // Scoped by what the job runs on, so one key and body on two scenes are two requests.
  job.request_hash =
      db::Sha256Hex((job.kind == "plan" ? job.scene_id : job.graph_id) + "\n" + job.request_json);
  job.created_at_ms = db::NowMs();
  auto stored = store_.EnqueueJob(job, limits_.max_live_jobs, limits_.max_live_jobs_per_client);
  if (!stored) {
    if (stored.error().code == ErrorCode::kResourceExhausted) {
      // The store says which limit was reached, the queue's or the client's.
      HttpResponse r =
          Problem(429, "too-many-requests", "Too many requests", stored.error().message);
      r.headers.emplace_back("Retry-After", "10");
      return r;
    }
    return Problem(stored.error());
  }
  if (stored->id != job.id && stored->request_hash != job.request_hash) {
    return FieldError("", "Idempotency-Key " + key + " was used with another request");
  }
  jobs_.Wake();
  HttpResponse r = Json(202, JobToJson(*stored).dump());
  r.headers.emplace_back("Location", "/v1/jobs/" + stored->id);
  return r;
}

HttpResponse Service::PostPlan(const HttpRequest& req) {
  auto record = store_.GetScene(req.params[0]);
  if (!record) return Problem(record.error());
  auto scene = ParseStoredScene(store_, record->json);
  if (!scene) return Problem(scene.error());
  auto request = ParsePlanRequest(req.body, limits_.plan, *scene);
  if (!request) return JsonError(request.error());
  if (request->threads == 0) request->threads = limits_.default_threads;
  db::JobRecord job;
  job.kind = "plan";
  job.scene_id = record->id;
  job.request_json = PlanRequestToJson(*request, *scene);
  return Accept(std::move(job), req);
}

HttpResponse Service::ListJobs(const HttpRequest& req) {
  PageParams page;
  if (auto bad = ReadPage(req, &page)) return *bad;
  std::string scene;
  if (const std::string* s = req.Query("scene")) scene = *s;
  if (!IsStorableText(scene)) return BadParameter("scene", "not a scene id");
  auto list = store_.ListJobs(scene, page.size, page.token);
  if (!list) {
    if (list.error().code == ErrorCode::kInvalidArgument) {
      return BadParameter("page_token", "not a token of this listing");
    }
    return Problem(list.error());
  }
  json items = json::array();
  for (const db::JobRecord& j : list->items)
    items.push_back(JobToJson(j));
  json j{{"items", items}};
  if (!list->next_page_token.empty()) j["next_page_token"] = list->next_page_token;
  return Json(200, j.dump());
}

HttpResponse Service::GetJob(const HttpRequest& req) {
  auto job = store_.GetJob(req.params[0]);
  if (!job) return Problem(job.error());
  if (job->state == db::JobState::kRunning) {
    if (auto live = jobs_.LiveProgress(job->id)) job->progress_json = *live;
  }
  return Json(200, JobToJson(*job).dump());
}

HttpResponse Service::CancelJob(const HttpRequest& req) {
  auto before = store_.GetJob(req.params[0]);
  if (!before) return Problem(before.error());
  if (db::IsFinal(before->state)) return Json(200, JobToJson(*before).dump());
  auto job = store_.RequestCancel(req.params[0]);
  if (!job) return Problem(job.error());
  jobs_.Cancel(job->id);
  return Json(202, JobToJson(*job).dump());
}

HttpResponse Service::JobEvents(const HttpRequest& req) {
  auto job = store_.GetJob(req.params[0]);
  if (!job) return Problem(job.error());
  if (streams_.fetch_add(1) >= limits_.max_event_streams) {
    streams_.fetch_sub(1);
    HttpResponse r = Problem(503, "unavailable", "Service unavailable",
                             "too many open event streams; poll GET /v1/jobs/{id} instead");
    r.headers.emplace_back("Retry-After", "5");
    return r;
  }
  // Releases the stream slot when the response (and so this guard) is destroyed.
  auto slot = std::shared_ptr<void>(nullptr, [this](void*) {
    streams_.fetch_sub(1);
  });
  HttpResponse r;
  r.content_type = "text/event-stream";
  r.headers.emplace_back("Cache-Control", "no-cache");
  const std::string id = job->id;
  r.stream = [this, id, slot](const StreamWriter& write) {
    using Clock = std::chrono::steady_clock;
    std::string last_state, last_progress;
    uint64_t seen = 0;
    auto last_write = Clock::now();
    auto event = [&](const char* name, const std::string& data) {
      last_write = Clock::now();
      return write(std::string("event: ") + name + "\ndata: " + data + "\n\n");
    };
    while (!stopping_) {
      auto now = store_.GetJob(id);
      if (!now) {
        event("done", ProblemJson(now.error()));
        return;
      }
      if (now->state == db::JobState::kRunning) {
        if (auto live = jobs_.LiveProgress(id)) now->progress_json = *live;
      }
      const std::string state = db::JobStateName(now->state);
      const std::string doc = JobToJson(*now).dump();
      if (state != last_state) {
        if (!event("state", doc)) return;
        last_state = state;
      }
      if (!now->progress_json.empty() && now->progress_json != last_progress) {
        if (!event("progress", now->progress_json)) return;
        last_progress = now->progress_json;
      }
      if (db::IsFinal(now->state)) {
        event("done", doc);
        return;
      }
      if (Clock::now() - last_write > std::chrono::duration<double>(limits_.event_keepalive_s)) {
        last_write = Clock::now();
        if (!write(": keep-alive\n\n")) return;
      }
      // A shared store tells of changes made by any process (LISTEN/NOTIFY): look again when
      // one comes, and at least every second for this process's own live progress.
      const int poll_ms = static_cast<int>(limits_.event_poll_interval_s * 1000);
      store_.WaitForJobChange(&seen, store_.shared() ? std::max(poll_ms, 1000) : poll_ms);
    }
  };
  return r;
}

// --- graphs ---------------------------------------------------------------------------------

Result<std::shared_ptr<const Service::LoadedGraph>> Service::Graph(const std::string& id) {
  auto cached = [&]() -> std::shared_ptr<const LoadedGraph> {
    std::lock_guard<std::mutex> lock(cache_mu_);
    for (auto it = cache_.begin(); it != cache_.end(); ++it) {
      if ((*it)->record.id == id) {
        auto found = *it;
        cache_.splice(cache_.begin(), cache_, it);
        return found;
      }
    }
    return nullptr;
  };
  if (auto found = cached()) return found;
  // One load at a time: concurrent misses on a large graph would each rebuild it (32 clients
  // took 15 s on a 46,655-node graph); the ones that waited find it cached.
  std::lock_guard<std::mutex> loading(load_mu_);
  if (auto found = cached()) return found;
  auto record = store_.GetGraph(id);
  if (!record) return tl::unexpected(record.error());
  auto scene = store_.GetScene(record->scene_id);
  if (!scene) return tl::unexpected(scene.error());
  auto loaded = std::make_shared<LoadedGraph>();
  const json scene_doc = json::parse(scene->json, nullptr, false);
  if (scene_doc.is_discarded() || !scene_doc.contains("bodies")) {
    return Fail(ErrorCode::kInternal, "stored scene " + scene->id + " is unreadable");
  }
  for (const json& body : scene_doc["bodies"])
    loaded->body_ids.push_back(body.value("id", -1));
  loaded->graph = DisassemblyGraph(record->root);
  for (const GraphNode& node : record->nodes)
    loaded->graph.Add(node.mask, node.decided_by);
  record->nodes.clear();
  record->nodes.shrink_to_fit();
  loaded->record = std::move(*record);
  loaded->layout = LayeredLayout(loaded->graph);
  loaded->counter = std::make_unique<SequenceCounter>(loaded->graph);
  for (const GraphNode& node : loaded->graph.nodes())
    loaded->in_layers.push_back(node.mask);
  std::sort(loaded->in_layers.begin(), loaded->in_layers.end(), [&](uint64_t a, uint64_t b) {
    const NodePosition& pa = loaded->layout.at(a);
    const NodePosition& pb = loaded->layout.at(b);
    return pa.layer != pb.layer ? pa.layer < pb.layer : pa.order < pb.order;
  });
  std::lock_guard<std::mutex> lock(cache_mu_);
  cache_.push_front(loaded);
  // A handful of graphs: a 46k-node graph takes a few MB with its layout and counts.
  while (cache_.size() > 8)
    cache_.pop_back();
  return std::shared_ptr<const LoadedGraph>(loaded);
}

HttpResponse Service::GetGraph(const HttpRequest& req) {
  auto g = Graph(req.params[0]);
  if (!g) return Problem(g.error());
  const LoadedGraph& lg = **g;
  json j{{"id", lg.record.id},
         {"scene", lg.record.scene_id},
         {"job", lg.record.job_id},
         {"root", MaskHex(lg.graph.root())},
         {"nodes", lg.graph.size()},
         {"bodies", lg.body_ids},
         {"summary", json::parse(lg.record.summary_json, nullptr, false)},
         {"created_at", Rfc3339(lg.record.created_at_ms)}};
  HttpResponse r = Json(200, j.dump());
  r.headers.emplace_back("ETag", "\"" + lg.record.id + "\"");
  return r;
}

HttpResponse Service::ListNodes(const HttpRequest& req) {
  PageParams page;
  if (auto bad = ReadPage(req, &page)) return *bad;
  std::optional<int> level;
  if (const std::string* l = req.Query("level")) {
    auto v = ParseMaskText(*l);
    if (!v || l->rfind("0x", 0) == 0 || *v > 64) {
      return BadParameter("level", "must be an integer from 0 to 64");
    }
    level = static_cast<int>(*v);
  }
  uint64_t offset = 0;
  if (!page.token.empty()) {
    auto v = ParseMaskText(page.token);
    if (!v || page.token.rfind("0x", 0) == 0) {
      return BadParameter("page_token", "not a token of this listing");
    }
    offset = *v;
  }
  auto g = Graph(req.params[0]);
  if (!g) return Problem(g.error());
  const LoadedGraph& lg = **g;
  // Nodes are kept sorted by layer: a level is a contiguous range.
  auto begin = lg.in_layers.begin(), end = lg.in_layers.end();
  if (level) {
    auto layer_of = [&](uint64_t m) {
      return lg.layout.at(m).layer;
    };
    begin = std::partition_point(lg.in_layers.begin(), lg.in_layers.end(), [&](uint64_t m) {
      return layer_of(m) < *level;
    });
    end = std::partition_point(begin, lg.in_layers.end(), [&](uint64_t m) {
      return layer_of(m) <= *level;
    });
  }
  const uint64_t total = static_cast<uint64_t>(end - begin);
  json items = json::array();
  uint64_t i = offset;
  for (; i < total && items.size() < static_cast<size_t>(page.size); ++i) {
    items.push_back(lg.Node(*(begin + static_cast<std::ptrdiff_t>(i))));
  }
  json j{{"items", items}, {"total", total}};
  if (i < total) j["next_page_token"] = std::to_string(i);
  return Json(200, j.dump());
}

HttpResponse Service::GetNode(const HttpRequest& req) {
  auto mask = ParseMaskText(req.params[1]);
  if (!mask) return NotFound("not a configuration mask: " + req.params[1]);
  auto g = Graph(req.params[0]);
  if (!g) return Problem(g.error());
  const LoadedGraph& lg = **g;
  if (!lg.graph.Contains(*mask)) {
    return NotFound("configuration " + MaskHex(*mask) + " is not a node of this graph");
  }
  json j = lg.Node(*mask);
  j["sequences"] = lg.counter->Count(*mask).ToString();
  json children = json::array(), parents = json::array();
  for (uint64_t c : lg.graph.Children(*mask)) {
    const int removed = __builtin_ctzll(*mask & ~c);
    children.push_back(
        {{"mask", MaskHex(c)}, {"removed", lg.body_ids[static_cast<size_t>(removed)]}});
  }
  for (uint64_t p : lg.graph.Parents(*mask)) {
    const int added = __builtin_ctzll(p & ~*mask);
    parents.push_back({{"mask", MaskHex(p)}, {"added", lg.body_ids[static_cast<size_t>(added)]}});
  }
  j["children"] = std::move(children);
  j["parents"] = std::move(parents);
  return Json(200, j.dump());
}

namespace {

// Parses "a:b,c:d" (body ids) into index pairs.
std::optional<std::vector<std::pair<int, int>>> ParseBefore(const std::string& text,
                                                            const std::function<int(int)>& index_of,
                                                            std::string* why) {
  std::vector<std::pair<int, int>> pairs;
  size_t start = 0;
  while (start <= text.size()) {
    size_t comma = text.find(',', start);
    if (comma == std::string::npos) comma = text.size();
    const std::string item = text.substr(start, comma - start);
    const size_t colon = item.find(':');
    if (colon == std::string::npos) {
      *why = "each constraint is a:b (body a removed before body b)";
      return std::nullopt;
    }
    int ids[2];
    for (int k = 0; k < 2; ++k) {
      const std::string part = k == 0 ? item.substr(0, colon) : item.substr(colon + 1);
      auto v = ParseMaskText(part);
      if (!v || part.rfind("0x", 0) == 0 || *v > INT32_MAX) {
        *why = "\"" + part + "\" is not a body id";
        return std::nullopt;
      }
      ids[k] = index_of(static_cast<int>(*v));
      if (ids[k] < 0) {
        *why = "no body with id " + part;
        return std::nullopt;
      }
    }
    pairs.emplace_back(ids[0], ids[1]);
    start = comma + 1;
  }
  return pairs;
}

bool Obeys(const Sequence& s, const std::vector<std::pair<int, int>>& before) {
  for (const auto& [a, b] : before) {
    int pa = -1, pb = -1;
    for (size_t i = 0; i < s.size(); ++i) {
      if (s[i] == a) pa = static_cast<int>(i);
      if (s[i] == b) pb = static_cast<int>(i);
    }
    if (pa >= 0 && pb >= 0 && pa > pb) return false;
  }
  return true;
}

}  // namespace

HttpResponse Service::ListSequences(const HttpRequest& req) {
  PageParams page;
  if (auto bad = ReadPage(req, &page)) return *bad;
  auto g = Graph(req.params[0]);
  if (!g) return Problem(g.error());
  const LoadedGraph& lg = **g;
  uint64_t from = lg.graph.root();
  if (const std::string* f = req.Query("from")) {
    auto v = ParseMaskText(*f);
    if (!v) return BadParameter("from", "must be a mask (0x1f or 31)");
    from = *v;
  }
  if (!lg.graph.Contains(from)) {
    return BadParameter("from", MaskHex(from) + " is not a node of this graph");
  }
  std::vector<std::pair<int, int>> before;
  if (const std::string* b = req.Query("before"); b && !b->empty()) {
    std::string why;
    auto pairs = ParseBefore(
        *b,
        [&](int id) {
          return lg.IndexOfId(id);
        },
        &why);
    if (!pairs) return BadParameter("before", why);
    before = std::move(*pairs);
  }
  BigUint offset;
  if (!page.token.empty()) {
    auto v = BigUint::FromString(page.token);
    if (!v) return BadParameter("page_token", "not a token of this listing");
    offset = *v;
  }
  const BigUint& total = lg.counter->Count(from);
  json items = json::array();
  BigUint next = offset;
  uint64_t scanned = 0;
  const BigUint one(1);
  // Without constraints a page is one unranking call; with them, ranks are scanned in chunks
  // and filtered, at most kMaxConstrainedScan per request (the token resumes the scan).
  const auto scan_until = std::chrono::steady_clock::now() +
                          std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                              std::chrono::duration<double>(kConstrainedPageSeconds));
  while (items.size() < static_cast<size_t>(page.size) && next < total &&
         scanned < (before.empty() ? 1 : kMaxConstrainedScan) &&
         (scanned == 0 || std::chrono::steady_clock::now() < scan_until)) {
    const size_t chunk = before.empty() ? static_cast<size_t>(page.size) : 1000;
    auto seqs = SequencesPage(*lg.counter, lg.graph, from, next, chunk);
    if (!seqs) return Problem(seqs.error());
    if (seqs->empty()) break;
    size_t used = 0;
    for (const Sequence& s : *seqs) {
      ++used;
      if (before.empty() || Obeys(s, before)) {
        items.push_back(lg.IdsOf(s));
        if (items.size() == static_cast<size_t>(page.size)) break;
      }
    }
    next += BigUint(used);
    scanned += before.empty() ? 1 : used;
  }
  json j{{"items", items}, {"from", MaskHex(from)}};
  if (before.empty()) j["total"] = total.ToString();
  if (next < total) j["next_page_token"] = next.ToString();
  return Json(200, j.dump());
}

HttpResponse Service::PostQuery(const HttpRequest& req) {
  auto g = Graph(req.params[0]);
  if (!g) return Problem(g.error());
  const LoadedGraph& lg = **g;
  auto parsed = ParseJson(req.body);
  if (!parsed) return JsonError(parsed.error());
  const json& j = *parsed;
  if (!j.is_object()) return FieldError("", "a query is an object with a \"type\"");
  const std::string type =
      j.contains("type") && j["type"].is_string() ? j["type"].get<std::string>() : std::string();
  static const std::map<std::string, std::vector<std::string>> kFields = {
      {"extract", {"type", "body"}},
      {"constrained", {"type", "before", "from"}},
      {"path", {"type", "from", "to"}}};
  auto spec = kFields.find(type);
  if (spec == kFields.end()) {
    return FieldError("/type", "must be \"extract\", \"constrained\" or \"path\"");
  }
  std::vector<FieldViolation> bad;
  for (const auto& [key, value] : j.items()) {
    if (std::find(spec->second.begin(), spec->second.end(), key) == spec->second.end()) {
      bad.push_back({"/" + EscapePointerToken(key), "unknown field for a " + type + " query"});
    }
  }
  auto mask_field = [&](const char* name, bool required) -> std::optional<uint64_t> {
    const std::string pointer = std::string("/") + name;
    if (!j.contains(name)) {
      if (required) bad.push_back({pointer, "required"});
      return std::nullopt;
    }
    const json& v = j[name];
    std::optional<uint64_t> m = v.is_string() ? ParseMaskText(v.get<std::string>()) : std::nullopt;
    if (!m) {
      bad.push_back({pointer, "must be a mask string such as \"0x1f\""});
    } else if (!lg.graph.Contains(*m)) {
      bad.push_back({pointer, MaskHex(*m) + " is not a node of this graph"});
      return std::nullopt;
    }
    return m;
  };
  auto body_field = [&](const json& v, const std::string& pointer) -> int {
    if (!v.is_number_integer()) {
      bad.push_back({pointer, "must be a body id"});
      return -1;
    }
    const int64_t id = v.get<int64_t>();
    const int index = id >= INT32_MIN && id <= INT32_MAX ? lg.IndexOfId(static_cast<int>(id)) : -1;
    if (index < 0) bad.push_back({pointer, "no body with id " + std::to_string(id)});
    return index;
  };
  auto path_json = [&](uint64_t from, const Sequence& removals) {
    json path = json::array({MaskHex(from)});
    uint64_t m = from;
    for (int index : removals) {
      m &= ~(uint64_t{1} << index);
      if (m != 0) path.push_back(MaskHex(m));
    }
    return path;
  };
  json out{{"type", type}};
  if (type == "extract") {
    int target = -1;
    if (!j.contains("body")) {
      bad.push_back({"/body", "required: the body to free"});
    } else {
      target = body_field(j["body"], "/body");
    }
    if (target >= 0 && !(lg.graph.root() & (uint64_t{1} << target))) {
      bad.push_back({"/body", "body is fixed: it is never removed"});
    }
    if (!bad.empty()) return Problem(Error{ErrorCode::kInvalidArgument, "invalid query", bad});
    auto removals = FewestRemovalsToFree(lg.graph, target);
    if (!removals) {
      if (removals.error().code != ErrorCode::kNotFound) return Problem(removals.error());
      out["found"] = false;
      out["reason"] = removals.error().message;
    } else {
      out["found"] = true;
      out["removals"] = lg.IdsOf(*removals);
      out["path"] = path_json(lg.graph.root(), *removals);
    }
  } else if (type == "constrained") {
    const uint64_t from = mask_field("from", false).value_or(lg.graph.root());
    std::vector<std::pair<int, int>> pairs;
    if (!j.contains("before") || !j["before"].is_array()) {
      bad.push_back({"/before", "required: an array of [a, b] pairs (a removed before b)"});
    } else {
      const json& list = j["before"];
      for (size_t i = 0; i < list.size(); ++i) {
        const std::string p = "/before/" + std::to_string(i);
        if (!list[i].is_array() || list[i].size() != 2) {
          bad.push_back({p, "must be a pair [a, b] of body ids"});
          continue;
        }
        const int a = body_field(list[i][0], p + "/0");
        const int b = body_field(list[i][1], p + "/1");
        if (a >= 0 && a == b) bad.push_back({p, "a body cannot precede itself"});
        pairs.emplace_back(a, b);
      }
    }
    if (!bad.empty()) return Problem(Error{ErrorCode::kInvalidArgument, "invalid query", bad});
    auto sequence = ConstrainedSequence(lg.graph, from, pairs);
    if (!sequence) {
      if (sequence.error().code != ErrorCode::kNotFound) return Problem(sequence.error());
      out["found"] = false;
      out["reason"] = sequence.error().message;
    } else {
      out["found"] = true;
      out["sequence"] = lg.IdsOf(*sequence);
      out["path"] = path_json(from, *sequence);
    }
  } else {
    const auto from = mask_field("from", false);
    const auto to = mask_field("to", true);
    if (!bad.empty()) return Problem(Error{ErrorCode::kInvalidArgument, "invalid query", bad});
    const uint64_t start = from.value_or(lg.graph.root());
    auto path = PathBetween(lg.graph, start, *to);
    if (!path) {
      if (path.error().code != ErrorCode::kNotFound) return Problem(path.error());
      out["found"] = false;
      out["reason"] = path.error().message;
    } else {
      out["found"] = true;
      json masks = json::array(), removed = json::array();
      for (size_t i = 0; i < path->size(); ++i) {
        masks.push_back(MaskHex((*path)[i]));
        if (i > 0) {
          const int index = __builtin_ctzll((*path)[i - 1] & ~(*path)[i]);
          removed.push_back(lg.body_ids[static_cast<size_t>(index)]);
        }
      }
      out["path"] = masks;
      out["removed"] = removed;
    }
  }
  return Json(200, out.dump());
}

// --- motions --------------------------------------------------------------------------------

HttpResponse Service::PostMotion(const HttpRequest& req) {
  auto g = Graph(req.params[0]);
  if (!g) return Problem(g.error());
  const LoadedGraph& lg = **g;
  auto request = ParseMotionRequest(req.body, limits_.plan.max_threads);
  if (!request) return JsonError(request.error());
  if (request->threads == 0) request->threads = limits_.default_threads;
  if (request->sequence.empty()) {
    // The graph's first destructive sequence (rank 0) from the root.
    if (!lg.graph.Contains(lg.graph.root())) {
      return FieldError("/sequence", "the graph has no sequence (its root is unstable); give one");
    }
    auto first = SequencesPage(*lg.counter, lg.graph, lg.graph.root(), BigUint(), 1);
    if (!first || first->empty()) {
      return FieldError("/sequence", "the graph has no complete sequence; give one");
    }
    for (int index : first->front())
      request->sequence.push_back(lg.body_ids[static_cast<size_t>(index)]);
  }
  auto scene = LoadScene(lg.record.scene_id);
  if (!scene) return Problem(scene.error());
  if (auto ok = ValidateMotionSequence(*scene, request->sequence); !ok) return Problem(ok.error());
  db::JobRecord job;
  job.kind = "motion";
  job.scene_id = lg.record.scene_id;
  job.graph_id = lg.record.id;
  job.request_json = MotionRequestToJson(*request);
  return Accept(std::move(job), req);
}

HttpResponse Service::ListMotions(const HttpRequest& req) {
  PageParams page;
  if (auto bad = ReadPage(req, &page)) return *bad;
  auto summary = store_.GetGraphSummary(req.params[0]);
  if (!summary) return Problem(summary.error());
  // The motion jobs of this graph, newest first: a page of the scene's jobs, filtered (a page
  // may hold fewer items than page_size; follow next_page_token to the end).
  auto list = store_.ListJobs(summary->scene_id, page.size, page.token);
  if (!list) {
    if (list.error().code == ErrorCode::kInvalidArgument) {
      return BadParameter("page_token", "not a token of this listing");
    }
    return Problem(list.error());
  }
  json items = json::array();
  for (const db::JobRecord& j : list->items) {
    if (j.kind == "motion" && j.graph_id == summary->id) items.push_back(JobToJson(j));
  }
  const std::string next = list->next_page_token;
  json j{{"items", items}};
  if (!next.empty()) j["next_page_token"] = next;
  return Json(200, j.dump());
}

// --- operations -----------------------------------------------------------------------------

HttpResponse Service::Healthz(const HttpRequest&) {
  return Json(200, R"({"status":"ok"})");
}

HttpResponse Service::Readyz(const HttpRequest&) {
  auto live = store_.CountLiveJobs();
  if (!ready_ || !live) {
    return Problem(503, "unavailable", "Service unavailable",
                   ready_ ? "the store does not answer" : "starting or stopping");
  }
  return Json(200,
              json{{"status", "ready"}, {"queued", live->first}, {"running", live->second}}.dump());
}

namespace {

// The check tasks of a shared store by state and worker, and every worker's totals.
std::string TaskMetrics(db::Store& store) {
  auto counts = store.CountTasks();
  if (!counts) return "";
  auto label = [](const std::string& text) {
    std::string out;
    for (char ch : text) {
      if (ch == '"' || ch == '\\') out += '\\';
      if (ch == '\n') {
        out += "\\n";
        continue;
      }
      out += ch;
    }
    return out;
  };
  std::string g;
  g += "# HELP dismantle_tasks Check tasks by state and worker (queued ones have no worker).\n";
  g += "# TYPE dismantle_tasks gauge\n";
  int64_t queued = 0;
  for (const auto& row : counts->tasks)
    if (row.state == "queued") queued += row.count;
  g += "dismantle_tasks{state=\"queued\",worker=\"\"} " + std::to_string(queued) + "\n";
  for (const auto& row : counts->tasks) {
    if (row.state == "queued") continue;
    g += "dismantle_tasks{state=\"" + label(row.state) + "\",worker=\"" + label(row.worker) +
         "\"} " + std::to_string(row.count) + "\n";
  }
  g += "# HELP dismantle_worker_tasks_done_total Check tasks each worker ended.\n";
  g += "# TYPE dismantle_worker_tasks_done_total counter\n";
  for (const auto& w : counts->workers) {
    g += "dismantle_worker_tasks_done_total{worker=\"" + label(w.id) + "\"} " +
         std::to_string(w.tasks_done) + "\n";
  }
  g += "# HELP dismantle_worker_check_seconds_total Time each worker spent in checks.\n";
  g += "# TYPE dismantle_worker_check_seconds_total counter\n";
  for (const auto& w : counts->workers) {
    g += "dismantle_worker_check_seconds_total{worker=\"" + label(w.id) + "\"} " +
         std::to_string(static_cast<double>(w.check_ms) / 1000.0) + "\n";
  }
  return g;
}

}  // namespace

HttpResponse Service::MetricsText(const HttpRequest&) {
  std::string gauges;
  if (auto live = store_.CountLiveJobs()) {
    gauges += "# HELP dismantle_jobs Jobs queued or running now.\n# TYPE dismantle_jobs gauge\n";
    gauges += "dismantle_jobs{state=\"queued\"} " + std::to_string(live->first) + "\n";
    gauges += "dismantle_jobs{state=\"running\"} " + std::to_string(live->second) + "\n";
  }
  gauges += "# HELP dismantle_event_streams Open server-sent event streams.\n";
  gauges += "# TYPE dismantle_event_streams gauge\n";
  gauges += "dismantle_event_streams " + std::to_string(streams_.load()) + "\n";
  if (geometry_ != nullptr) {
    // Where plans got their scene's contact geometry: memory, the store, or a fresh build.
    const GeometryCacheStats g = geometry_->stats();
    gauges += "# HELP dismantle_geometry_requests_total Scene geometry requests by source.\n";
    gauges += "# TYPE dismantle_geometry_requests_total counter\n";
    gauges +=
        "dismantle_geometry_requests_total{source=\"memory\"} " + std::to_string(g.hits) + "\n";
    gauges +=
        "dismantle_geometry_requests_total{source=\"store\"} " + std::to_string(g.loads) + "\n";
    gauges +=
        "dismantle_geometry_requests_total{source=\"build\"} " + std::to_string(g.builds) + "\n";
    gauges += "# HELP dismantle_geometry_cache_bytes Prepared scene geometry held in memory.\n";
    gauges += "# TYPE dismantle_geometry_cache_bytes gauge\n";
    gauges += "dismantle_geometry_cache_bytes " + std::to_string(g.bytes) + "\n";
  }
  if (store_.shared()) gauges += TaskMetrics(store_);
  HttpResponse r;
  r.content_type = "text/plain; version=0.0.4";
  r.body = metrics_.Render(gauges);
  return r;
}

HttpResponse Service::OpenApi(const HttpRequest&) {
  HttpResponse r = Json(200, std::string(OpenApiDocument()));
  return r;
}

}  // namespace dismantle::api
