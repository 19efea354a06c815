#include "server/cli.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "api/asap_import.h"
#include "api/scene_json.h"
#include "api/stability_json.h"
#include "core/geometry/body_geometry.h"
#include "core/physics/stability.h"

namespace dismantle {
namespace {

constexpr int kExitOk = 0;
constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;

Result<std::string> ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Fail(ErrorCode::kNotFound, "cannot read " + path.string());
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

int ReportError(const Error& error) {
  std::fprintf(stderr, "error: %s\n", error.ToString().c_str());
  return error.code == ErrorCode::kInternal ? kExitInternal : kExitBadInput;
}

// Resolves mesh files relative to the scene file's folder; mesh ids need the server's store.
MeshResolver FileResolver(const std::filesystem::path& base) {
  return [base](const MeshRef& ref) -> Result<std::shared_ptr<const TriangleMesh>> {
    if (ref.kind == MeshRef::Kind::kId) {
      return FailField(ref.pointer,
                       "mesh ids are resolved by the server; from the command line use "
                       "\"file\": \"path.obj\"");
    }
    std::filesystem::path path(ref.value);
    if (path.is_relative()) path = base / path;
    auto bytes = ReadFile(path);
    if (!bytes) return FailField(ref.pointer, "cannot read mesh file " + path.string());
    std::string ext = path.extension().string();
    for (char& c : ext)
      c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    auto mesh = ParseMesh(*bytes, ext == ".obj" ? "obj" : ext == ".stl" ? "stl" : "");
    if (!mesh) return FailField(ref.pointer, path.string() + ": " + mesh.error().message);
    return std::make_shared<const TriangleMesh>(std::move(*mesh));
  };
}

Result<Scene> LoadScene(const std::string& file) {
  auto text = ReadFile(file);
  if (!text) return tl::unexpected(text.error());
  return ParseScene(*text, FileResolver(std::filesystem::path(file).parent_path()));
}

// Parses "1,2,5" into body ids and then a mask; fixed bodies are accepted (always present).
Result<uint64_t> MaskFromIds(const Scene& scene, const std::string& list, std::vector<int>* ids) {
  uint64_t mask = 0;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    char* end = nullptr;
    const long long id = std::strtoll(item.c_str(), &end, 10);
    if (end == item.c_str() || *end != '\0' || id < 0 || id > 1000000000) {
      return FailField("--bodies", "'" + item + "' is not a body id");
    }
    const int index = scene.IndexOf(static_cast<int>(id));
    if (index < 0) return FailField("--bodies", "no body with id " + item);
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
  if (json) {
    std::printf("%s\n", StabilityReportToJson(*report, ids).c_str());
    return kExitOk;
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
  import_asap->add_option("--mesh-prefix", asap.mesh_prefix,
                          "prefix written before <part>.obj (default: the folder)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitBadInput;
  }
  try {
    if (*check) return RunCheck(scene_file, bodies, json, settings);
    if (*validate) return RunValidate(validate_file);
    if (*import_asap) return RunImportAsap(asap_dir, asap);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "internal error: %s\n", e.what());
    return kExitInternal;
  }
  return kExitBadInput;
}

}  // namespace dismantle
