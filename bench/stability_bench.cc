// Stability-check benchmark: for every family of analytic cases, how many verdicts are right and
// how long a check takes (mean and max wall time, one thread).
//   stability_bench [--random N] [--seed S] [--family NAME] [--verbose]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "core/geometry/body_geometry.h"
#include "core/physics/stability.h"
#include "tests/support/scene_families.h"

int main(int argc, char** argv) {
  int random = 300;
  int large = 30;
  uint32_t seed = 1;
  std::string only;
  bool verbose = false;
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
    else {
      std::fprintf(stderr, "usage: %s [--random N] [--seed S] [--family NAME] [--verbose]\n",
                   argv[0]);
      return 2;
    }
  }
  struct Row {
    int cases = 0, correct = 0, false_stable = 0, false_unstable = 0;
    double sum = 0, max = 0, realizations = 0;
  };
  std::map<std::string, Row> rows;
  std::vector<std::string> order;
  int wrong_total = 0;
  for (const dismantle::testing::Case& c : dismantle::testing::AllCases(random, seed, large)) {
    if (!only.empty() && c.family != only) continue;
    auto geometry = dismantle::BuildSceneGeometry(c.scene);
    if (!geometry) {
      std::fprintf(stderr, "%s %s: %s\n", c.family.c_str(), c.name.c_str(),
                   geometry.error().ToString().c_str());
      return 1;
    }
    auto report = dismantle::CheckStability(c.scene, **geometry, c.mask, options);
    if (!report) {
      std::fprintf(stderr, "%s: %s\n", c.name.c_str(), report.error().ToString().c_str());
      return 1;
    }
    if (!rows.count(c.family)) order.push_back(c.family);
    Row& r = rows[c.family];
    ++r.cases;
    const bool ok = report->stable == c.expected_stable;
    r.correct += ok;
    if (!ok) {
      ++wrong_total;
      (report->stable ? r.false_stable : r.false_unstable)++;
    }
    r.sum += report->wall_time;
    r.max = std::max(r.max, report->wall_time);
    r.realizations += report->realizations;
    if (verbose || !ok) {
      std::printf("%-16s %-22s expect %-8s got %-8s margin %+8.4f  %7.1f ms %6ld steps  %s\n",
                  c.family.c_str(), c.name.c_str(), c.expected_stable ? "stable" : "unstable",
                  report->stable ? "stable" : "unstable", c.margin, report->wall_time * 1e3,
                  static_cast<long>(report->steps), report->reason.c_str());
    }
  }
  std::printf(
      "\n| family | cases | correct | false stable | false unstable | mean ms | max ms | mean "
      "realizations |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (const std::string& f : order) {
    const Row& r = rows[f];
    std::printf("| %s | %d | %d | %d | %d | %.1f | %.1f | %.0f |\n", f.c_str(), r.cases, r.correct,
                r.false_stable, r.false_unstable, 1e3 * r.sum / r.cases, 1e3 * r.max,
                r.realizations / r.cases);
  }
  return wrong_total == 0 ? 0 : 1;
}
