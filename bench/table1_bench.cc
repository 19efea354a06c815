// Table I of the paper, rebuilt: for each experiment scene and each optimization, the wall time,
// simulations started and simulations that ran to the end, then the speed-up of the best
// optimization over None. All runs side by side in one process.
//   table1_bench [--threads N] [--opt LIST] [--trace] [--option NAME=VALUE ...] [SCENE.json ...]
//   (default: examples/experiment{1,2,3,4}.json; --opt runs only those optimization sets, e.g.
//   --opt A+B+C+D; --trace prints every stability check: mask, verdict, cost, reason; --option
//   sets a stability option, as in `dismantle check`)
//   table1_bench --certificate [--threads N] [--option ...] [SCENE.json ...]
//   (Table I without optimizations, simulation only and with the static-equilibrium
//   certificate, side by side: times, checks decided by the certificate, its programs' share of
//   the checks' time, and the counts, which must agree)
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "api/stability_json.h"
#include "core/geometry/body_geometry.h"
#include "core/geometry/contact_graph.h"
#include "core/graph/graph_builder.h"
#include "core/physics/stability.h"
#include "server/thread_pool.h"
#include "tests/support/scene_files.h"

int main(int argc, char** argv) {
  using namespace dismantle;  // NOLINT: a benchmark's main
  int threads = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  std::vector<std::string> files;
  std::vector<std::string> opts = {"none", "A", "B", "A+B", "C", "D", "A+B+D", "A+B+C+D"};
  bool trace = false;
  bool certificate = false;
  StabilityOptions stability;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) {
      threads = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--opt") && i + 1 < argc) {
      opts = {argv[++i]};
    } else if (!std::strcmp(argv[i], "--trace")) {
      trace = true;
    } else if (!std::strcmp(argv[i], "--certificate")) {
      certificate = true;
    } else if (!std::strcmp(argv[i], "--option") && i + 1 < argc) {
      const std::string arg = argv[++i];
      const size_t eq = arg.find('=');
      auto set = eq == std::string::npos
                     ? Result<bool>(Fail(ErrorCode::kInvalidArgument, "expected NAME=VALUE"))
                     : SetStabilityOption(stability, arg.substr(0, eq),
                                          std::atof(arg.c_str() + eq + 1), "--option");
      if (!set) {
        std::fprintf(stderr, "--option %s: %s\n", arg.c_str(), set.error().ToString().c_str());
        return 2;
      }
    } else {
      files.emplace_back(argv[i]);
    }
  }
  if (files.empty()) {
    for (int e = 1; e <= 4; ++e) {
      const std::string f =
          std::string(DISMANTLE_SOURCE_DIR) + "/examples/experiment" + std::to_string(e) + ".json";
      if (std::filesystem::exists(f)) files.push_back(f);
    }
  }
  if (certificate) {
    std::printf(
        "Table I without optimizations, %d threads: time in seconds (checks, stable), simulation "
        "only and with the static-equilibrium certificate\n\n",
        threads);
    std::printf(
        "| scene | simulation only | with certificate | speed-up | decided by statics | "
        "programs' time, s (share of checks' time) | largest program (rows x columns) | stable "
        "| sequences |\n|---|---|---|---|---|---|---|---|---|\n");
  } else {
    std::printf("Time in seconds (simulations started, ran to the end); %d threads for D\n\n",
                threads);
    std::string header = "| scene |", rule = "|---|";
    for (const std::string& o : opts) {
      header += " " + std::string(o == "none" ? "None" : o) + " |";
      rule += "---|";
    }
    std::printf("%s speedup | stable | sequences |\n%s---|---|---|\n", header.c_str(),
                rule.c_str());
  }
  int status = 0;
  double total_off = 0.0, total_on = 0.0;  // certificate mode: summed wall times
  for (const std::string& file : files) {
    auto scene = testing::LoadSceneFile(file);
    if (!scene) {
      std::fprintf(stderr, "%s: %s\n", file.c_str(), scene.error().ToString().c_str());
      return 2;
    }
    auto geometry = BuildSceneGeometry(*scene);
    auto contacts = BuildContactGraph(*scene);
    if (!geometry || !contacts) return 2;
    PlanInput input;
    input.root = scene->MovableMask();
    input.demonstrations = scene->DemonstrationIndices();
    input.contact_graph = &*contacts;
    const std::shared_ptr<const SceneGeometry> shared = *geometry;
    const Scene& model = *scene;
    if (certificate) {
      // The same graph twice, without optimizations: simulation only, then with the
      // certificate before every simulation.
      struct Run {
        PlanCounters counters;
        std::atomic<int64_t> decided{0}, programs{0}, rows{0}, columns{0};
        std::atomic<int64_t> statics_us{0}, check_us{0};
      };
      Run runs[2];
      for (int with = 0; with < 2; ++with) {
        StabilityOptions o = stability;
        o.statics_certificate = with;
        Run* run = &runs[with];
        StabilityFn fn = [&model, shared, o, run](uint64_t mask,
                                                  const CancelToken& token) -> Result<Verdict> {
          auto report = CheckStability(model, *shared, mask, o, token);
          if (!report) return tl::unexpected(report.error());
          run->decided += report->decided_by_statics;
          run->programs += report->statics_programs;
          run->statics_us += static_cast<int64_t>(report->statics_seconds * 1e6);
          run->check_us += static_cast<int64_t>(report->wall_time * 1e6);
          int64_t r = run->rows.load();
          while (report->statics_rows > r &&
                 !run->rows.compare_exchange_weak(r, report->statics_rows)) {
          }
          int64_t c = run->columns.load();
          while (report->statics_columns > c &&
                 !run->columns.compare_exchange_weak(c, report->statics_columns)) {
          }
          return report->verdict;
        };
        ThreadRunner runner(threads);
        PlanOptions options;
        options.optimizations = *ParseOptimizations("none", "opt");
        auto plan = BuildDisassemblyGraph(input, fn, options, runner);
        if (!plan) {
          std::fprintf(stderr, "%s: %s\n", file.c_str(), plan.error().ToString().c_str());
          return 2;
        }
        run->counters = plan->counters;
      }
      const PlanCounters& off = runs[0].counters;
      const PlanCounters& on = runs[1].counters;
      const bool agree =
          off.stable_configurations == on.stable_configurations && off.sequences == on.sequences;
      if (!agree) {
        std::fprintf(stderr, "%s: the certificate changes the graph\n", file.c_str());
        status = 1;
      }
      total_off += off.wall_seconds;
      total_on += on.wall_seconds;
      const double statics_s = runs[1].statics_us.load() * 1e-6;
      const double checks_s = runs[1].check_us.load() * 1e-6;
      std::printf(
          "| %s | %.2f (%lld, %lld) | %.2f (%lld, %lld) | %.2f | %lld of %lld | %.3f (%.1f %%) | "
          "%lld x %lld | %lld%s | %s%s |\n",
          std::filesystem::path(file).stem().string().c_str(), off.wall_seconds,
          static_cast<long long>(off.attempts), static_cast<long long>(off.stable_configurations),
          on.wall_seconds, static_cast<long long>(on.attempts),
          static_cast<long long>(on.stable_configurations),
          off.wall_seconds / std::max(on.wall_seconds, 1e-6),
          static_cast<long long>(runs[1].decided.load()), static_cast<long long>(on.attempts),
          statics_s, 100.0 * statics_s / std::max(checks_s, 1e-9),
          static_cast<long long>(runs[1].rows.load()),
          static_cast<long long>(runs[1].columns.load()),
          static_cast<long long>(on.stable_configurations), agree ? "" : " (differs)",
          on.sequences.c_str(), agree ? "" : " (differs)");
      std::fflush(stdout);
      continue;
    }
    StabilityFn fn = [&model, shared, trace, stability](
                         uint64_t mask, const CancelToken& token) -> Result<Verdict> {
      auto report = CheckStability(model, *shared, mask, stability, token);
      if (!report) return tl::unexpected(report.error());
      if (trace) {
        std::fprintf(stderr,
                     "  check %#llx: %s, %lld evaluations (%lld in %lld Jacobians), %lld steps, "
                     "%lld LU, %.0f ms, t=%.2f s %s\n",
                     static_cast<unsigned long long>(mask),
                     std::string(VerdictName(report->verdict)).c_str(),
                     static_cast<long long>(report->realizations),
                     static_cast<long long>(report->jacobian_realizations),
                     static_cast<long long>(report->jacobians),
                     static_cast<long long>(report->steps),
                     static_cast<long long>(report->factorizations), report->wall_time * 1e3,
                     report->simulated_time, report->reason.c_str());
      }
      return report->verdict;
    };
    ThreadRunner runner(threads);
    std::string row = "| " + std::filesystem::path(file).stem().string();
    double none_time = 0, best_time = 1e300;
    std::string stable, sequences;
    for (const std::string& o : opts) {
      PlanOptions options;
      auto parsed = ParseOptimizations(o, "opt");
      if (!parsed) {
        std::fprintf(stderr, "--opt %s: %s\n", o.c_str(), parsed.error().ToString().c_str());
        return 2;
      }
      options.optimizations = *parsed;
      auto plan = BuildDisassemblyGraph(input, fn, options, runner);
      if (!plan) {
        std::fprintf(stderr, "%s %s: %s\n", file.c_str(), o.c_str(),
                     plan.error().ToString().c_str());
        return 2;
      }
      const PlanCounters& c = plan->counters;
      char cell[96];
      std::snprintf(cell, sizeof(cell), " | %.2f (%lld, %lld)", c.wall_seconds,
                    static_cast<long long>(c.attempts), static_cast<long long>(c.fully_simulated));
      row += cell;
      if (&o == &opts.front()) {
        none_time = c.wall_seconds;
        stable = std::to_string(c.stable_configurations);
        sequences = c.sequences;
      } else if (std::to_string(c.stable_configurations) != stable || c.sequences != sequences) {
        std::fprintf(stderr, "%s: %s disagrees with %s\n", file.c_str(), o.c_str(),
                     opts.front().c_str());
        status = 1;
      }
      best_time = std::min(best_time, c.wall_seconds);
    }
    char tail[160];
    std::snprintf(tail, sizeof(tail), " | %.0f | %s | %s |", none_time / std::max(best_time, 1e-3),
                  stable.c_str(), sequences.c_str());
    std::printf("%s%s\n", row.c_str(), tail);
    std::fflush(stdout);
  }
  if (certificate) {
    std::printf("| total | %.2f | %.2f | %.2f | | | | | |\n", total_off, total_on,
                total_off / std::max(total_on, 1e-6));
  }
  return status;
}
