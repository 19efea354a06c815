// GLPK against COIN-OR Clp on the static-equilibrium programs of our scenes (statics.h): the
// program of each scene's full configuration, solved by each solver and method, side by side.
// Built only with -DDISMANTLE_LP_COMPARISON=ON (it needs both libglpk-dev and coinor-libclp-dev;
// the product links Clp only).
//   lp_solver_bench [--repeats N]
#include <glpk.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include <ClpSimplex.hpp>

#include "core/geometry/body_geometry.h"
#include "core/physics/statics.h"
#include "tests/support/scene_families.h"
#include "tests/support/scene_files.h"

namespace {

using dismantle::StaticsProblem;

struct Solve {
  bool optimal = false;
  double objective = 0.0;
};

Solve SolveClp(const StaticsProblem& p, bool dual) {
  ClpSimplex model;
  model.setLogLevel(0);
  std::vector<double> upper = p.col_upper;
  for (double& u : upper)
    if (std::isinf(u)) u = COIN_DBL_MAX;
  model.loadProblem(p.columns, p.rows, p.column_start.data(), p.entry_row.data(),
                    p.entry_value.data(), p.col_lower.data(), upper.data(), p.cost.data(),
                    p.rhs.data(), p.rhs.data());
  if (dual) {
    model.dual();
  } else {
    model.primal();
  }
  return {model.status() == 0, model.objectiveValue()};
}

Solve SolveGlpk(const StaticsProblem& p, bool dual) {
  glp_prob* lp = glp_create_prob();
  glp_set_obj_dir(lp, GLP_MIN);
  glp_add_rows(lp, p.rows);
  glp_add_cols(lp, p.columns);
  for (int r = 0; r < p.rows; ++r)
    glp_set_row_bnds(lp, r + 1, GLP_FX, p.rhs[r], p.rhs[r]);
  // GLPK's arrays are 1-based.
  std::vector<int> ia(1), ja(1);
  std::vector<double> ar(1);
  for (int c = 0; c < p.columns; ++c) {
    glp_set_col_bnds(lp, c + 1, std::isinf(p.col_upper[c]) ? GLP_LO : GLP_DB, p.col_lower[c],
                     std::isinf(p.col_upper[c]) ? 0.0 : p.col_upper[c]);
    glp_set_obj_coef(lp, c + 1, p.cost[c]);
    for (int e = p.column_start[c]; e < p.column_start[c + 1]; ++e) {
      ia.push_back(p.entry_row[e] + 1);
      ja.push_back(c + 1);
      ar.push_back(p.entry_value[e]);
    }
  }
  glp_load_matrix(lp, static_cast<int>(ia.size()) - 1, ia.data(), ja.data(), ar.data());
  glp_smcp parm;
  glp_init_smcp(&parm);
  parm.msg_lev = GLP_MSG_OFF;
  parm.meth = dual ? GLP_DUALP : GLP_PRIMAL;
  const int rc = glp_simplex(lp, &parm);
  Solve s{rc == 0 && glp_get_status(lp) == GLP_OPT, glp_get_obj_val(lp)};
  glp_delete_prob(lp);
  return s;
}

// Median seconds of `repeats` calls.
double Time(const std::function<Solve()>& f, int repeats, Solve* last) {
  std::vector<double> t;
  for (int k = 0; k < repeats; ++k) {
    const auto start = std::chrono::steady_clock::now();
    *last = f();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  using namespace dismantle;  // NOLINT: a benchmark's main
  int repeats = 20;
  for (int i = 1; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--repeats")) repeats = std::max(1, std::atoi(argv[++i]));
  }
  std::vector<testing::Case> cases;
  for (int e = 1; e <= 4; ++e) {
    const std::string f =
        std::string(DISMANTLE_SOURCE_DIR) + "/examples/experiment" + std::to_string(e) + ".json";
    auto scene = testing::LoadSceneFile(f);
    if (!scene) continue;
    testing::Case c;
    c.name = "experiment" + std::to_string(e);
    c.mask = scene->MovableMask();
    c.scene = std::move(*scene);
    cases.push_back(std::move(c));
  }
  cases.push_back(testing::JengaTower(6, testing::JengaLevel::kFull, false));
  cases.push_back(testing::BrickWall(5, testing::WallRemoval::kNone));
  cases.push_back(testing::MasonryArch(17, 1.4));
  cases.push_back(testing::BrickWall(11, testing::WallRemoval::kNone));
  cases.push_back(testing::JengaTower(18, testing::JengaLevel::kFull, false));
  cases.push_back(testing::JengaTower(18, testing::JengaLevel::kOneSide, false));

  std::printf("Median of %d solves, ms (objective: the smallest total imbalance)\n\n", repeats);
  std::printf(
      "| scene | bodies | rows | columns | nonzeros | Clp dual | Clp primal | GLPK dual | GLPK "
      "primal | objective (Clp, GLPK) |\n|---|---|---|---|---|---|---|---|---|---|\n");
  StabilityOptions options;
  for (const testing::Case& c : cases) {
    auto geometry = BuildSceneGeometry(c.scene);
    if (!geometry) return 2;
    const StaticsProblem p = BuildStaticsProblem(c.scene, **geometry, c.mask, options);
    Solve clp, glpk, tmp;
    const double clp_dual = Time(
        [&] {
          return SolveClp(p, true);
        },
        repeats, &clp);
    const double clp_primal = Time(
        [&] {
          return SolveClp(p, false);
        },
        repeats, &tmp);
    const double glpk_dual = Time(
        [&] {
          return SolveGlpk(p, true);
        },
        repeats, &glpk);
    const double glpk_primal = Time(
        [&] {
          return SolveGlpk(p, false);
        },
        repeats, &tmp);
    std::printf("| %s | %zu | %d | %d | %zu | %.3f | %.3f | %.3f | %.3f | %.2e%s, %.2e%s |\n",
                (c.family.empty() ? c.name : c.family + " " + c.name).c_str(), p.free_bodies.size(),
                p.rows, p.columns, p.entry_value.size(), clp_dual * 1e3, clp_primal * 1e3,
                glpk_dual * 1e3, glpk_primal * 1e3, clp.objective, clp.optimal ? "" : " (failed)",
                glpk.objective, glpk.optimal ? "" : " (failed)");
    std::fflush(stdout);
  }
  return 0;
}
