#include "server/cli.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#include "api/asap_import.h"
#include "api/plan_json.h"
#include "api/planning.h"
#include "api/scene_json.h"
#include "api/stability_json.h"
#include "api/tokens.h"
#include "core/geometry/body_geometry.h"
#include "core/geometry/contact_graph.h"
#include "core/graph/graph_builder.h"
#include "core/physics/stability.h"
#include "server/cli_common.h"
#include "server/motion_cli.h"
#include "server/serve.h"
#include "server/thread_pool.h"
#include "server/worker.h"

namespace dismantle {
namespace {

Result<uint64_t> MaskFromIds(const Scene& scene, const std::string& list, std::vector<int>* ids) {
  auto parsed = ParseIdList(list, "--bodies");
  if (!parsed) return tl::unexpected(parsed.error());
  uint64_t mask = 0;
  for (int id : *parsed) {
    const int index = scene.IndexOf(id);
    if (index < 0) return FailField("--bodies", "no body with id " + std::to_string(id));
    if (!scene.bodies[index].fixed) mask |= uint64_t{1} << index;
  }
  for (size_t i = 0; i < scene.bodies.size(); ++i) {
    if ((mask >> i) & 1u) ids->push_back(scene.bodies[i].id);
  }
  if (mask == 0) return FailField("--bodies", "names no movable body");
  return mask;
}

Result<bool> ApplyOptions(const std::vector<std::string>& settings, StabilityOptions* options) {
  for (const std::string& s : settings) {
    const size_t eq = s.find('=');
    const std::string pointer = "--option " + s;
    if (eq == std::string::npos) return FailField(pointer, "expected NAME=VALUE");
    char* end = nullptr;
    const std::string value = s.substr(eq + 1);
    const double v = std::strtod(value.c_str(), &end);
    if (end == value.c_str() || *end != '\0') return FailField(pointer, "value is not a number");
    auto ok = SetStabilityOption(*options, s.substr(0, eq), v, pointer);
    if (!ok) return ok;
  }
  return options->Validate("/options");
}

int RunCheck(const std::string& scene_file, const std::string& bodies, bool json,
             const std::vector<std::string>& settings) {
  auto scene = LoadScene(scene_file);
  if (!scene) return ReportError(scene.error());
  StabilityOptions options;
  if (auto ok = ApplyOptions(settings, &options); !ok) return ReportError(ok.error());
  std::vector<int> ids;
  uint64_t mask = scene->MovableMask();
  if (!bodies.empty()) {
    auto m = MaskFromIds(*scene, bodies, &ids);
    if (!m) return ReportError(m.error());
    mask = *m;
  } else {
    for (const Body& b : scene->bodies) {
      if (!b.fixed) ids.push_back(b.id);
    }
  }
  GeometryOptions geometry_options;
  geometry_options.cylinder_sides = options.cylinder_sides;
  auto geometry = BuildSceneGeometry(*scene, geometry_options);
  if (!geometry) return ReportError(geometry.error());
  auto report = CheckStability(*scene, **geometry, mask, options);
  if (!report) return ReportError(report.error());
  const int exit_code = report->verdict == Verdict::kUndecided ? kExitUndecided : kExitOk;
  if (json) {
    std::printf("%s\n", StabilityReportToJson(*report, ids).c_str());
    return exit_code;
  }
  if (report->verdict == Verdict::kUndecided) {
    std::printf("undecided: %s (%.0f ms, %lld steps, %d attempts)\n", report->reason.c_str(),
                report->wall_time * 1e3, static_cast<long long>(report->steps), report->attempts);
    return exit_code;
  }
  if (report->stable) {
    std::printf("stable: %zu bodies stayed put for %.2f s (%.0f ms, %lld steps)\n", ids.size(),
                report->simulated_time, report->wall_time * 1e3,
                static_cast<long long>(report->steps));
  } else {
    std::string who = report->first_mover >= 0 ? "body " + std::to_string(report->first_mover)
                                               : std::string("the configuration");
    std::printf("unstable: %s %s (%.0f ms, %lld steps)\n", who.c_str(), report->reason.c_str(),
                report->wall_time * 1e3, static_cast<long long>(report->steps));
  }
  return kExitOk;
}

struct PlanArgs {
  std::string scene_file;
  std::string demos_file;
  std::string optimizations = "A,B,C,D";
  int threads = 0;
  bool json = false;
  int64_t max_configurations = 1000000;
  double time_limit_s = 600.0;
  std::vector<std::string> settings;
  std::string goal = "graph";
  int target = 0;        ///< --target: body id (free)
  std::string from_ids;  ///< --from: comma-separated body ids (removable)
};

// The goals other than the graph: removable, sequence, free.
int RunGoalCommand(const PlanArgs& args, const Scene& scene, PlanRequest request,
                   TaskRunner& runner, const ProgressFn& progress) {
  auto geometry = BuildSceneGeometry(scene, PlanGeometryOptions(request));
  if (!geometry) return ReportError(geometry.error());
  auto ids_of = [&scene](const std::vector<int>& bodies) {
    std::string out;
    for (int b : bodies)
      out += (out.empty() ? "" : ",") + std::to_string(scene.bodies[b].id);
    return out.empty() ? std::string("(none)") : out;
  };
  auto counters_line = [](const PlanCounters& c) {
    std::printf("  %.2f s, %lld checks (%lld stable, %lld undecided)%s\n", c.wall_seconds,
                static_cast<long long>(c.attempts), static_cast<long long>(c.stable_configurations),
                static_cast<long long>(c.undecided),
                c.truncated ? (" truncated: " + c.truncated_reason).c_str() : "");
  };
  if (request.goal == PlanGoal::kRemovable) {
    uint64_t from = 0;
    std::stringstream list(args.from_ids);
    for (std::string token; std::getline(list, token, ',');) {
      if (token.empty()) continue;
      char* end = nullptr;
      const long id = std::strtol(token.c_str(), &end, 10);
      const int index = (*end == '\0') ? scene.IndexOf(static_cast<int>(id)) : -1;
      if (index < 0 || scene.bodies[index].fixed) {
        return ReportError(Error{
            ErrorCode::kInvalidArgument, "--from: " + token + " is not a movable body id", {}});
      }
      from |= uint64_t{1} << index;
    }
    request.from = from;
    auto r = RunRemovable(scene, *geometry, request, runner, progress);
    if (!r) return ReportError(r.error());
    if (args.json) {
      std::printf("%s\n", RemovableResultToJson(*r, scene).c_str());
      return kExitOk;
    }
    std::printf("removable (the rest stays): %s; the configuration itself is %s\n",
                ids_of(r->removable).c_str(), std::string(VerdictName(r->from_verdict)).c_str());
    counters_line(r->counters);
    return kExitOk;
  }
  if (request.goal == PlanGoal::kSequence) {
    auto r = RunSequence(scene, *geometry, request, runner, progress);
    if (!r) return ReportError(r.error());
    if (args.json) {
      std::printf("%s\n", SequenceResultToJson(*r, scene).c_str());
      return kExitOk;
    }
    if (r->found) {
      std::printf("sequence: %s\n", ids_of(r->sequence).c_str());
    } else {
      std::printf("no sequence found\n");
    }
    counters_line(r->counters);
    return kExitOk;
  }
  const int index = scene.IndexOf(args.target);
  if (index < 0 || scene.bodies[index].fixed) {
    return ReportError(
        Error{ErrorCode::kInvalidArgument,
              "--target: " + std::to_string(args.target) + " is not a movable body id",
              {}});
  }
  request.target = index;
  auto r = RunFree(scene, *geometry, request, runner, progress);
  if (!r) return ReportError(r.error());
  if (args.json) {
    std::printf("%s\n", FreeResultToJson(*r, scene).c_str());
    return kExitOk;
  }
  if (r->found) {
    std::printf("free body %d after %zu removals: %s\n", args.target, r->removals.size(),
                ids_of(r->removals).c_str());
  } else {
    std::printf("body %d cannot be freed\n", args.target);
  }
  counters_line(r->counters);
  return kExitOk;
}

int RunPlanCommand(const PlanArgs& args) {
  auto scene = LoadScene(args.scene_file);
  if (!scene) return ReportError(scene.error());
  StabilityOptions options;
  if (auto ok = ApplyOptions(args.settings, &options); !ok) return ReportError(ok.error());
  auto optimizations = ParseOptimizations(args.optimizations, "--opt");
  if (!optimizations) return ReportError(optimizations.error());
  std::vector<std::vector<int>> demo_ids = scene->demonstrations;
  std::string demo_prefix = "/demonstrations";
  if (!args.demos_file.empty()) {
    auto text = ReadFile(args.demos_file);
    if (!text) return ReportError(text.error());
    auto parsed = ParseDemonstrations(*text);
    if (!parsed) return ReportError(parsed.error());
    demo_ids = std::move(*parsed);
    demo_prefix = args.demos_file;
  }
  auto demos = DemonstrationIndices(*scene, demo_ids, demo_prefix);
  if (!demos) return ReportError(demos.error());

  PlanRequest request;
  auto goal = ParsePlanGoal(args.goal, "--goal");
  if (!goal) return ReportError(goal.error());
  request.goal = *goal;
  request.optimizations = *optimizations;
  request.max_configurations = args.max_configurations;
  request.time_limit_s = args.time_limit_s;
  request.stability = options;
  const int threads = args.threads > 0
                          ? args.threads
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  ThreadRunner runner(threads);
  const bool bar = !args.json && isatty(STDERR_FILENO);
  ProgressFn progress;
  if (bar) {
    progress = [](const PlanProgress& p) {
      const int width = 30;
      const int done = p.levels > 0 ? (p.level + 1) * width / p.levels : width;
      std::fprintf(
          stderr, "\r[%s%s] level %d/%d  %lld evaluated, %lld stable, %lld simulated, %.1f s",
          std::string(done, '#').c_str(), std::string(width - done, '.').c_str(), p.level + 1,
          p.levels, static_cast<long long>(p.evaluated), static_cast<long long>(p.stable),
          static_cast<long long>(p.attempts), p.elapsed_s);
      std::fflush(stderr);
    };
  }
  if (request.goal != PlanGoal::kGraph) {
    const int code = RunGoalCommand(args, *scene, request, runner, progress);
    if (bar) std::fprintf(stderr, "\n");
    return code;
  }
  auto result = RunPlan(*scene, *demos, request, runner, progress);
  if (bar) std::fprintf(stderr, "\n");
  if (!result) return ReportError(result.error());
  if (args.json) {
    std::printf("%s\n", PlanSummaryToJson(*result, *scene, *optimizations).c_str());
    return kExitOk;
  }
  const PlanCounters& c = result->counters;
  std::printf("%s: %lld stable configurations, %s sequences%s\n", optimizations->ToString().c_str(),
              static_cast<long long>(c.stable_configurations), c.sequences.c_str(),
              c.truncated ? (" (truncated: " + c.truncated_reason + ")").c_str() : "");
  std::printf(
      "  %.2f s, %lld checks (%lld found stable, %lld decided by statics), decided by A %lld, "
      "B %lld, C %lld\n",
      c.wall_seconds, static_cast<long long>(c.attempts), static_cast<long long>(c.fully_simulated),
      static_cast<long long>(c.decided_by_statics), static_cast<long long>(c.decided_by_a),
      static_cast<long long>(c.decided_by_b), static_cast<long long>(c.decided_by_c));
  if (c.undecided > 0) {
    std::printf("  %lld configurations undecided (treated as not stable):",
                static_cast<long long>(c.undecided));
    for (uint64_t mask : c.undecided_configurations)
      std::printf(" %s", MaskHex(mask).c_str());
    std::printf("%s\n", c.undecided > static_cast<int64_t>(c.undecided_configurations.size())
                            ? " ..."
                            : "");
  }
  std::printf("  clusters of the root:");
  for (uint64_t cluster : result->root_clusters) {
    std::printf(" {");
    bool first = true;
    for (uint64_t rest = cluster; rest != 0; rest &= rest - 1) {
      std::printf(first ? "%d" : ",%d", scene->bodies[__builtin_ctzll(rest)].id);
      first = false;
    }
    std::printf("}");
  }
  std::printf("\n");
  return kExitOk;
}

int RunValidate(const std::string& scene_file) {
  auto scene = LoadScene(scene_file);
  if (!scene) return ReportError(scene.error());
  std::printf("%s\n", SceneToJson(*scene, 2).c_str());
  return kExitOk;
}

int RunImportAsap(const std::string& dir, AsapImportOptions options) {
  const std::filesystem::path root(dir);
  auto config = ReadFile(root / "config.json");
  if (!config) return ReportError(config.error());
  if (options.mesh_prefix.empty()) options.mesh_prefix = (root / "").string();
  auto scene = ImportAsapAssembly(*config, options);
  if (!scene) return ReportError(scene.error());
  std::printf("%s\n", scene->c_str());
  return kExitOk;
}

}  // namespace

int RunCli(int argc, char** argv) {
  CLI::App app{"dismantle: physics-based disassembly planning"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "dismantle 0.1.0");

  std::string scene_file, bodies;
  bool json = false;
  std::vector<std::string> settings;
  CLI::App* check = app.add_subcommand("check", "Is a scene, or a subset of its bodies, stable?");
  check->add_option("scene", scene_file, "scene JSON file")->required();
  check->add_option("--bodies", bodies, "comma-separated body ids (default: all movable)");
  check->add_flag("--json", json, "print one JSON object");
  check->add_option("--option", settings,
                    "stability option NAME=VALUE (repeatable), e.g. simulated_time=2");

  PlanArgs plan_args;
  CLI::App* plan = app.add_subcommand("plan", "Build the disassembly graph (Algorithm 1)");
  plan->add_option("scene", plan_args.scene_file, "scene JSON file")->required();
  plan->add_option("--demos", plan_args.demos_file,
                   "JSON array of demonstrations, each an array of body ids in assembly order");
  plan->add_option("--opt", plan_args.optimizations,
                   "optimizations: none, or letters of A,B,C,D (D implies C); default A,B,C,D");
  plan->add_option("--threads", plan_args.threads, "worker threads for D (default: cores)");
  plan->add_flag("--json", plan_args.json, "print one JSON object with a summary");
  plan->add_option("--max-configurations", plan_args.max_configurations,
                   "configuration budget (the plan ends truncated when it is reached)");
  plan->add_option("--time-limit", plan_args.time_limit_s, "wall-time budget, seconds");
  plan->add_option("--option", plan_args.settings, "stability option NAME=VALUE (repeatable)");
  plan->add_option("--goal", plan_args.goal,
                   "graph (default), sequence (one complete sequence), free (--target), "
                   "removable (--from)");
  plan->add_option("--target", plan_args.target, "free: the body id to free");
  plan->add_option("--from", plan_args.from_ids,
                   "removable: comma-separated body ids of the configuration (default: all)");

  std::string validate_file;
  CLI::App* validate =
      app.add_subcommand("validate", "Validate a scene and print it normalised, with masses");
  validate->add_option("scene", validate_file, "scene JSON file")->required();

  std::string asap_dir;
  AsapImportOptions asap;
  CLI::App* import_asap = app.add_subcommand(
      "import-asap", "Convert an ASAP assembly folder (config.json + <part>.obj) to a scene");
  import_asap->add_option("dir", asap_dir, "folder with config.json and the OBJ parts")->required();
  import_asap->add_option("--scale", asap.scale, "units to metres (default 0.01: cm)");
  import_asap->add_option("--density", asap.density, "kg/m^3");
  import_asap->add_option("--friction", asap.friction, "Coulomb friction coefficient");
  import_asap->add_option("--fixed", asap.fixed_ids, "ids of parts welded to the world")
      ->delimiter(',');
  import_asap->add_option("--name", asap.name, "scene name");
  import_asap->add_option("--mesh-prefix", asap.mesh_prefix,
                          "prefix written before <part>.obj (default: the folder)");

  MotionArgs motion_args;
  CLI::App* motion = AddMotionSubcommand(app, &motion_args);

  ServeConfig serve_config;
  CLI::App* serve = app.add_subcommand(
      "serve", "Run the HTTP server (flags marked (Env:...) also read that variable)");
  serve->add_option("--host", serve_config.http.host, "address to bind")
      ->envname("DISMANTLE_HOST")
      ->capture_default_str();
  serve->add_option("--port", serve_config.http.port, "port; 0 picks a free one (printed)")
      ->envname("DISMANTLE_PORT")
      ->check(CLI::Range(0, 65535))
      ->capture_default_str();
  serve
      ->add_option("--db", serve_config.db_path,
                   "SQLite database file (created if missing), or a postgresql:// URL shared by "
                   "several servers and workers")
      ->envname("DISMANTLE_DB")
      ->capture_default_str();
  serve
      ->add_option("--workers", serve_config.workers,
                   "jobs run at once in this process (0: none; `dismantle worker` processes run "
                   "them from a shared store)")
      ->envname("DISMANTLE_WORKERS")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  serve
      ->add_option("--lease", serve_config.lease_s,
                   "shared store: seconds a job's lease lasts unrenewed (how soon another process "
                   "takes the jobs of one that died)")
      ->envname("DISMANTLE_LEASE")
      ->check(CLI::Range(1.0, 3600.0))
      ->capture_default_str();
  serve
      ->add_option("--check-threads", serve_config.check_threads,
                   "shared store: threads that run any plan's checks when this server runs jobs "
                   "(0: the machine's cores)")
      ->envname("DISMANTLE_CHECK_THREADS")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  serve
      ->add_option("--http-threads", serve_config.http.threads,
                   "connection threads (each keep-alive client or event stream holds one)")
      ->envname("DISMANTLE_HTTP_THREADS")
      ->check(CLI::Range(2, 1024))
      ->capture_default_str();
  serve
      ->add_option("--max-heavy-requests", serve_config.limits.heavy.max_concurrent,
                   "requests that compute on a connection thread (a scene's contacts) at once; "
                   "more get 503")
      ->envname("DISMANTLE_MAX_HEAVY_REQUESTS")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  serve
      ->add_option("--request-time-limit", serve_config.limits.heavy.time_limit_s,
                   "seconds such a request may compute (503 after)")
      ->envname("DISMANTLE_REQUEST_TIME_LIMIT")
      ->check(CLI::Range(0.1, 3600.0))
      ->capture_default_str();
  serve
      ->add_option("--header-timeout", serve_config.http.header_timeout_s,
                   "seconds a request's line and headers may take to arrive (408 after)")
      ->envname("DISMANTLE_HEADER_TIMEOUT")
      ->check(CLI::Range(1, 3600))
      ->capture_default_str();
  serve
      ->add_option("--max-client-connections", serve_config.http.max_client_connections,
                   "connections one client address may hold at once, 0 for no limit "
                   "(loopback clients are not limited unless --limit-loopback-clients)")
      ->envname("DISMANTLE_MAX_CLIENT_CONNECTIONS")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  serve
      ->add_flag("--limit-loopback-clients", serve_config.http.limit_loopback_clients,
                 "apply --max-client-connections to loopback clients too")
      ->envname("DISMANTLE_LIMIT_LOOPBACK_CLIENTS");
  serve
      ->add_option("--default-threads", serve_config.limits.default_threads,
                   "threads of a plan that does not ask (optimization D)")
      ->envname("DISMANTLE_DEFAULT_THREADS")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  serve
      ->add_option("--max-threads", serve_config.limits.plan.max_threads,
                   "most threads a plan may ask for")
      ->envname("DISMANTLE_MAX_THREADS")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  serve
      ->add_option("--geometry-cache-bytes", serve_config.geometry_cache.max_bytes,
                   "memory for prepared scene geometry (convex pieces), least recently used "
                   "dropped first")
      ->envname("DISMANTLE_GEOMETRY_CACHE_BYTES")
      ->capture_default_str();
  serve
      ->add_option("--geometry-cache-entries", serve_config.geometry_cache.max_entries,
                   "scenes (x geometry options) whose prepared geometry is kept in memory")
      ->envname("DISMANTLE_GEOMETRY_CACHE_ENTRIES")
      ->check(CLI::Range(size_t{1}, size_t{1} << 20))
      ->capture_default_str();
  serve->add_option("--max-body-bytes", serve_config.limits.max_body_bytes, "largest JSON body")
      ->envname("DISMANTLE_MAX_BODY_BYTES")
      ->capture_default_str();
  serve->add_option("--max-mesh-bytes", serve_config.limits.max_mesh_bytes, "largest mesh upload")
      ->envname("DISMANTLE_MAX_MESH_BYTES")
      ->capture_default_str();
  serve->add_option("--max-bodies", serve_config.limits.scene.max_bodies, "bodies per scene")
      ->envname("DISMANTLE_MAX_BODIES")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  serve
      ->add_option("--max-triangles-per-mesh", serve_config.limits.scene.max_triangles_per_mesh,
                   "triangles per mesh")
      ->envname("DISMANTLE_MAX_TRIANGLES_PER_MESH")
      ->capture_default_str();
  serve
      ->add_option("--max-triangles-per-scene", serve_config.limits.scene.max_triangles_per_scene,
                   "triangles per scene")
      ->envname("DISMANTLE_MAX_TRIANGLES_PER_SCENE")
      ->capture_default_str();
  serve
      ->add_option("--max-demonstrations", serve_config.limits.max_demonstrations,
                   "demonstrations per scene")
      ->envname("DISMANTLE_MAX_DEMONSTRATIONS")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  serve
      ->add_option("--max-live-jobs", serve_config.limits.max_live_jobs,
                   "jobs queued or running before new plans get 429")
      ->envname("DISMANTLE_MAX_LIVE_JOBS")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  serve
      ->add_option("--max-jobs-per-client", serve_config.limits.max_live_jobs_per_client,
                   "jobs one token (or address, without tokens) may have queued or running; 0 "
                   "for no limit but --max-live-jobs")
      ->envname("DISMANTLE_MAX_JOBS_PER_CLIENT")
      ->check(CLI::Range(0, 1000000))
      ->capture_default_str();
  serve
      ->add_option("--max-configurations", serve_config.limits.plan.max_configurations,
                   "largest configuration budget a plan may ask for")
      ->envname("DISMANTLE_MAX_CONFIGURATIONS")
      ->check(CLI::Range(int64_t{1}, int64_t{1} << 40))
      ->capture_default_str();
  serve
      ->add_option("--max-time-limit", serve_config.limits.plan.max_time_limit_s,
                   "longest time budget a plan may ask for, seconds")
      ->envname("DISMANTLE_MAX_TIME_LIMIT")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  serve
      ->add_option("--max-event-streams", serve_config.limits.max_event_streams,
                   "concurrent server-sent event streams")
      ->envname("DISMANTLE_MAX_EVENT_STREAMS")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  serve
      ->add_option("--log-level", serve_config.log_level,
                   "trace, debug, info, warn, error, critical or off")
      ->envname("DISMANTLE_LOG_LEVEL")
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeLast)  // the last one given wins
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}))
      ->capture_default_str();
  serve->add_flag("!--no-access-log", serve_config.http.access_log, "do not log each request");
  serve->add_option("--load", serve_config.load_scenes,
                    "scene files stored at start unless a scene of that name exists");
  serve->add_option("--load-mesh-root", serve_config.load_mesh_roots,
                    "a folder whose mesh files --load scenes may name besides their own folder "
                    "(repeatable)");
  serve_config.web_root = DISMANTLE_SOURCE_DIR "/web";
  serve->add_option("--web-root", serve_config.web_root, "folder of the viewer served at /")
      ->envname("DISMANTLE_WEB_ROOT")
      ->capture_default_str();
  serve
      ->add_option("--vendor-root", serve_config.vendor_root,
                   "node_modules folder with three and cytoscape (default: beside --web-root)")
      ->envname("DISMANTLE_VENDOR_ROOT");

  serve
      ->add_option("--max-db-size", serve_config.max_db_bytes,
                   "bytes the database may grow to (writes beyond get 507); 0 for the disk's size")
      ->envname("DISMANTLE_MAX_DB_SIZE")
      ->check(CLI::Range(int64_t{0}, int64_t{1} << 50))
      ->capture_default_str();
  serve
      ->add_option("--storage-reserve", serve_config.limits.storage_reserve_bytes,
                   "bytes kept free for jobs' results: uploads that would leave less get 507")
      ->envname("DISMANTLE_STORAGE_RESERVE")
      ->check(CLI::Range(int64_t{0}, int64_t{1} << 50))
      ->capture_default_str();
  serve
      ->add_option("--auth-token-file", serve_config.auth_token_file,
                   "API tokens (hashed); required unless --host is loopback. A missing file is "
                   "created with one write token, printed once")
      ->envname("DISMANTLE_AUTH_TOKEN_FILE");
  serve
      ->add_option("--allowed-host", serve_config.allowed_hosts,
                   "a host name clients use for this server (Host header), besides localhost "
                   "and the bound address; repeatable")
      ->envname("DISMANTLE_ALLOWED_HOSTS")
      ->delimiter(',');

  WorkerConfig worker_config;
  CLI::App* worker = app.add_subcommand(
      "worker", "Run jobs from a shared store (PostgreSQL) and nothing else, on any machine");
  worker->add_option("--db", worker_config.db, "the postgresql:// URL the servers use")
      ->envname("DISMANTLE_DB")
      ->required();
  worker->add_option("--jobs", worker_config.jobs, "jobs run at once")
      ->envname("DISMANTLE_WORKER_JOBS")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  worker
      ->add_option("--threads", worker_config.threads,
                   "threads that run check tasks of any plan (0: the machine's cores)")
      ->envname("DISMANTLE_WORKER_THREADS")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  worker
      ->add_option("--lease", worker_config.lease_s,
                   "seconds a job's lease lasts unrenewed: how soon another process takes the "
                   "jobs of a worker that died")
      ->envname("DISMANTLE_LEASE")
      ->check(CLI::Range(1.0, 3600.0))
      ->capture_default_str();
  worker->add_option("--log-level", worker_config.log_level, "trace, debug, info, warn or error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();

  std::string token_file, token_name, token_scope = "write";
  CLI::App* token = app.add_subcommand("token", "Manage API tokens");
  token->require_subcommand(1);
  CLI::App* token_create = token->add_subcommand(
      "create", "Make a token, add its hash to the token file and print the token (once)");
  token_create->add_option("--file", token_file, "the token file (created if missing)")->required();
  token_create->add_option("--name", token_name, "who holds it (quotas are kept per name)")
      ->required();
  token_create->add_option("--scope", token_scope, "read (GET only) or write (everything)")
      ->check(CLI::IsMember({"read", "write"}))
      ->capture_default_str();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitBadInput;
  }
  try {
    if (*serve) {
      if (serve_config.vendor_root.empty()) {
        serve_config.vendor_root =
            (std::filesystem::path(serve_config.web_root) / ".." / "node_modules").string();
      }
      if (serve_config.limits.max_event_streams >= serve_config.http.threads) {
        // Each stream holds a connection thread: leave threads for ordinary requests.
        serve_config.limits.max_event_streams = std::max(0, serve_config.http.threads / 2);
      }
      return RunServe(serve_config);
    }
    if (*worker) return RunWorker(worker_config);
    if (*token_create) {
      auto made = api::AddToken(
          token_file, token_scope == "read" ? api::TokenScope::kRead : api::TokenScope::kWrite,
          token_name);
      if (!made) {
        std::fprintf(stderr, "dismantle token create: %s\n", made.error().message.c_str());
        return kExitBadInput;
      }
      std::printf("%s\n", made->c_str());
      return kExitOk;
    }
    if (*check) return RunCheck(scene_file, bodies, json, settings);
    if (*plan) return RunPlanCommand(plan_args);
    if (*motion) return RunMotionCommand(motion_args);
    if (*validate) return RunValidate(validate_file);
    if (*import_asap) return RunImportAsap(asap_dir, asap);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "internal error: %s\n", e.what());
    return kExitInternal;
  }
  return kExitBadInput;
}

}  // namespace dismantle
