// Stability-check benchmark: for every family of analytic cases, how many verdicts are right,
// how many undecided, and how long a check takes (mean, median, p99 and max wall time, one
// thread). The packed families (Jenga towers of 6, 12 and 18 levels) come after the others.
//   stability_bench [--random N] [--large N] [--seed S] [--family NAME] [--case TEXT] [--verbose]
//                   [--packed-levels N] [--option NAME=VALUE ...] [--before]
// --before also runs every case with the protocol as it was before the settle shortcuts (plain
// Hunt-Crossley in the settle, no drive test, BDF order 5) and prints both, side by side.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "api/stability_json.h"
#include "core/geometry/body_geometry.h"
#include "core/physics/stability.h"
#include "tests/support/scene_families.h"

int main(int argc, char** argv) {
  int random = 300;
  int large = 30;
  uint32_t seed = 1;
  std::string only;
  std::string name_part;  // --case: only the cases whose name contains it
  bool verbose = false;
  bool before = false;
  int packed_levels = 18;   // 0: no packed families
  int single_removals = 0;  // > 0: a Jenga tower of this many levels with each block pulled
  dismantle::StabilityOptions options;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--random") && i + 1 < argc)
      random = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--large") && i + 1 < argc)
      large = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--seed") && i + 1 < argc)
      seed = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--family") && i + 1 < argc)
      only = argv[++i];
    else if (!std::strcmp(argv[i], "--case") && i + 1 < argc)
      name_part = argv[++i];
    else if (!std::strcmp(argv[i], "--verbose"))
      verbose = true;
    else if (!std::strcmp(argv[i], "--accuracy") && i + 1 < argc)
      options.accuracy = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--time") && i + 1 < argc)
      options.simulated_time = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--settle") && i + 1 < argc)
      options.settle_time = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--interval") && i + 1 < argc)
      options.check_interval = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--sink") && i + 1 < argc)
      options.contact_sink = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--vt") && i + 1 < argc)
      options.transition_velocity = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--lin-damp") && i + 1 < argc)
      options.settle_damping = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--ang-damp") && i + 1 < argc)
      options.settle_angular_damping = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--preload") && i + 1 < argc)
      options.initial_preload = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--hc") && i + 1 < argc)
      options.hunt_crossley = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--before"))
      before = true;
    else if (!std::strcmp(argv[i], "--packed-levels") && i + 1 < argc)
      packed_levels = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--single-removals") && i + 1 < argc)
      single_removals = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--option") && i + 1 < argc) {
      const std::string arg = argv[++i];
      const size_t eq = arg.find('=');
      if (eq == std::string::npos ||
          !dismantle::SetStabilityOption(options, arg.substr(0, eq),
                                         std::atof(arg.c_str() + eq + 1), "--option")) {
        std::fprintf(stderr, "--option %s: expected a known NAME=VALUE\n", arg.c_str());
        return 2;
      }
    } else {
      std::fprintf(stderr,
                   "usage: %s [--random N] [--seed S] [--family NAME] [--case TEXT] [--verbose]\n",
                   argv[0]);
      return 2;
    }
  }
  struct Row {
    int cases = 0, correct = 0, undecided = 0, false_stable = 0, false_unstable = 0;
    double sum = 0, max = 0, realizations = 0;
    std::vector<double> times;
    std::vector<double> simulated;  // the checks the certificate did not decide
    int by_statics = 0;
  };
  auto quantile = [](std::vector<double> v, double q) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5)];
  };
  // Column 0: the options given; column 1 (with --before): the same without the shortcuts.
  dismantle::StabilityOptions old_options = options;
  old_options.settle_hunt_crossley = options.hunt_crossley;
  old_options.settle_drive_accel = 0.0;
  old_options.bdf_max_order = 5;
  const int columns = before ? 2 : 1;
  std::map<std::string, Row> rows[2];
  std::vector<std::string> order;
  int wrong_total = 0;
  std::vector<dismantle::testing::Case> cases = dismantle::testing::AllCases(random, seed, large);
  if (single_removals > 0) {
    // The Jenga question: a whole tower with one block pulled stands, whichever block it is.
    const dismantle::testing::Case full = dismantle::testing::JengaTower(
        single_removals, dismantle::testing::JengaLevel::kFull, true);
    for (size_t b = 0; b < full.scene.bodies.size(); ++b) {
      dismantle::testing::Case c = full;
      c.family = "jenga_pull_one";
      c.name = std::to_string(single_removals) + " levels, block " +
               std::to_string(full.scene.bodies[b].id) + " pulled";
      c.mask = full.mask & ~(uint64_t{1} << b);
      c.expected_stable = true;
      cases.push_back(std::move(c));
    }
  }
  if (packed_levels > 0) {
    for (dismantle::testing::Case& c : dismantle::testing::PackedCases(packed_levels))
      cases.push_back(std::move(c));
  }
  for (const dismantle::testing::Case& c : cases) {
    if (!only.empty() && c.family != only) continue;
    if (!name_part.empty() && c.name.find(name_part) == std::string::npos) continue;
    auto geometry = dismantle::BuildSceneGeometry(c.scene);
    if (!geometry) {
      std::fprintf(stderr, "%s %s: %s\n", c.family.c_str(), c.name.c_str(),
                   geometry.error().ToString().c_str());
      return 1;
    }
    if (!rows[0].count(c.family)) order.push_back(c.family);
    for (int col = 0; col < columns; ++col) {
      auto report =
          dismantle::CheckStability(c.scene, **geometry, c.mask, col == 0 ? options : old_options);
      if (!report) {
        std::fprintf(stderr, "%s: %s\n", c.name.c_str(), report.error().ToString().c_str());
        return 1;
      }
      Row& r = rows[col][c.family];
      ++r.cases;
      const bool undecided = report->verdict == dismantle::Verdict::kUndecided;
      const bool ok = !undecided && report->stable == c.expected_stable;
      r.correct += ok;
      if (undecided) {
        ++wrong_total;
        ++r.undecided;
      } else if (!ok) {
        ++wrong_total;
        (report->stable ? r.false_stable : r.false_unstable)++;
      }
      r.times.push_back(report->wall_time);
      if (report->decided_by_statics) {
        ++r.by_statics;
      } else {
        r.simulated.push_back(report->wall_time);
      }
      r.sum += report->wall_time;
      r.max = std::max(r.max, report->wall_time);
      r.realizations += report->realizations;
      if (verbose || !ok) {
        std::printf(
            "%-6s %-16s %-22s expect %-8s got %-8s margin %+8.4f  %7.1f ms %6ld steps %4ld jac "
            "%4ld lu %5ld evals %d att %s  %s\n",
            col == 0 ? "" : "before", c.family.c_str(), c.name.c_str(),
            c.expected_stable ? "stable" : "unstable",
            std::string(dismantle::VerdictName(report->verdict)).c_str(), c.margin,
            report->wall_time * 1e3, static_cast<long>(report->steps),
            static_cast<long>(report->jacobians), static_cast<long>(report->factorizations),
            static_cast<long>(report->realizations), report->attempts, report->fallback.c_str(),
            report->reason.c_str());
      }
    }
  }
  if (before) {
    std::printf(
        "\n| family | cases | correct before / now | mean ms before / now | max ms before / now | "
        "mean realizations before / now |\n");
    std::printf("|---|---|---|---|---|---|\n");
    for (const std::string& f : order) {
      const Row& r = rows[0][f];
      const Row& b = rows[1][f];
      std::printf("| %s | %d | %d / %d | %.1f / %.1f | %.1f / %.1f | %.0f / %.0f |\n", f.c_str(),
                  r.cases, b.correct, r.correct, 1e3 * b.sum / b.cases, 1e3 * r.sum / r.cases,
                  1e3 * b.max, 1e3 * r.max, b.realizations / b.cases, r.realizations / r.cases);
    }
    return wrong_total == 0 ? 0 : 1;
  }
  std::printf(
      "\n| family | cases | correct | undecided | false stable | false unstable | mean ms | median "
      "ms | p99 ms | max ms | max/median | mean realizations | decided by statics | max/median "
      "simulated |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const std::string& f : order) {
    const Row& r = rows[0][f];
    const double median = quantile(r.times, 0.5);
    // The certificate decides unstable cases in about a millisecond: over the simulated checks
    // alone the ratio says whether the simulation has outliers.
    const double sim_median = quantile(r.simulated, 0.5);
    const double sim_max =
        r.simulated.empty() ? 0.0 : *std::max_element(r.simulated.begin(), r.simulated.end());
    std::printf(
        "| %s | %d | %d | %d | %d | %d | %.1f | %.1f | %.1f | %.1f | %.1f | %.0f | %d | %.1f |\n",
        f.c_str(), r.cases, r.correct, r.undecided, r.false_stable, r.false_unstable,
        1e3 * r.sum / r.cases, 1e3 * median, 1e3 * quantile(r.times, 0.99), 1e3 * r.max,
        median > 0 ? r.max / median : 0.0, r.realizations / r.cases, r.by_statics,
        sim_median > 0 ? sim_max / sim_median : 0.0);
  }
  return wrong_total == 0 ? 0 : 1;
}
