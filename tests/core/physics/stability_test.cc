// Verdicts of the stability check against analytic truth, plus determinism, threads,
// cancellation, the watchdog and option validation.
#include "core/physics/stability.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "api/scene_json.h"
#include "core/geometry/body_geometry.h"
#include "tests/support/scene_families.h"
#include "tests/support/scene_files.h"

namespace dismantle {
namespace {

using testing::AllCases;
using testing::Case;
using testing::LoadExample;

// The simulation is under test here: the static-equilibrium certificate, which would decide
// most falls without it, is off (statics_test.cc and statics_soundness_test.cc test it).
Result<StabilityReport> Check(const Case& c, const StabilityOptions& options = {},
                              const CancelToken& cancel = CancelToken()) {
  auto geometry = BuildSceneGeometry(c.scene);
  EXPECT_TRUE(geometry.has_value()) << (geometry ? "" : geometry.error().ToString());
  if (!geometry) return tl::unexpected(geometry.error());
  StabilityOptions simulation_only = options;
  simulation_only.statics_certificate = 0;
  return CheckStability(c.scene, **geometry, c.mask, simulation_only, cancel);
}

std::string Describe(const Case& c, const StabilityReport& r) {
  std::ostringstream out;
  out << c.family << " " << c.name << ": expected " << (c.expected_stable ? "stable" : "unstable")
      << ", margin " << c.margin << ", got " << (r.stable ? "stable" : "unstable") << " ("
      << r.reason << ")";
  return out.str();
}

// 300 random 2-6 box towers (margins of at least 2 mm), every verdict right.
TEST(StabilityTest, RandomTowersMatchAnalyticTruth) {
  int wrong = 0, stable = 0;
  for (const Case& c : AllCases(300, 1)) {
    if (c.family != "random_tower") continue;
    auto report = Check(c);
    ASSERT_TRUE(report.has_value()) << report.error().ToString();
    stable += c.expected_stable;
    if (report->stable != c.expected_stable) {
      ++wrong;
      ADD_FAILURE() << Describe(c, *report);
    }
  }
  EXPECT_EQ(wrong, 0);
  // The family must exercise both verdicts.
  EXPECT_GT(stable, 90);
  EXPECT_LT(stable, 210);
}

// Packed structures: Jenga towers of 6, 12 and 18 levels whose neighbours touch with zero gap
// (flush edges everywhere), full, with a level left with its middle block, one side block or
// both; masonry arches at 0.7 and 1.4 of Heyman's minimum thickness. Every verdict right and
// none undecided. (Before the clipping fix in polytope_contact, most towers ran into the
// watchdog.)
TEST(StabilityTest, PackedStructuresMatchAnalyticTruth) {
  int wrong = 0;
  for (const Case& c : testing::PackedCases(18)) {
    auto report = Check(c);
    ASSERT_TRUE(report.has_value()) << report.error().ToString();
    std::printf("%-6s %-55s %-9s %6.0f ms %5lld steps %d attempt(s)\n", c.family.c_str(),
                c.name.c_str(), std::string(VerdictName(report->verdict)).c_str(),
                report->wall_time * 1e3, static_cast<long long>(report->steps), report->attempts);
    if (report->verdict == Verdict::kUndecided || report->stable != c.expected_stable) {
      ++wrong;
      ADD_FAILURE() << Describe(c, *report);
    }
  }
  EXPECT_EQ(wrong, 0);
}

// The band Newton matrix changes the cost of a check, not its verdict: the same verdicts as
// dense on a 12-level tower (each level kind) and the largest arch, and the band is what large
// packed structures get by default.
TEST(StabilityTest, BandAndDenseNewtonMatricesAgree) {
  StabilityOptions dense;
  dense.band_newton = 0;
  int banded = 0;
  for (const Case& c : testing::PackedCases(12)) {
    const bool jenga12 = c.family == "jenga" && c.name.rfind("12 levels", 0) == 0 &&
                         c.name.find("swapped") != std::string::npos;
    const bool arch17 = c.family == "arch" && c.name.rfind("17 voussoirs", 0) == 0;
    if (!jenga12 && !arch17) continue;
    auto band = Check(c);
    auto full = Check(c, dense);
    ASSERT_TRUE(band && full);
    EXPECT_EQ(band->verdict, full->verdict) << Describe(c, *band);
    EXPECT_EQ(band->verdict, c.expected_stable ? Verdict::kStable : Verdict::kUnstable)
        << Describe(c, *band);
    EXPECT_FALSE(full->band_newton);
    if (jenga12) {
      EXPECT_TRUE(band->band_newton) << c.name;
      ++banded;
    }
  }
  EXPECT_EQ(banded, 4);
}

// Towers of 0.4-1.2 m blocks weighing up to tonnes: stiffness scales with load, tolerances with
// size.
TEST(StabilityTest, MetreScaleTowersMatchAnalyticTruth) {
  for (const Case& c : AllCases(0, 1, 30)) {
    if (c.family.rfind("random_tower_x", 0) != 0) continue;
    auto report = Check(c);
    ASSERT_TRUE(report.has_value()) << report.error().ToString();
    EXPECT_EQ(report->stable, c.expected_stable) << Describe(c, *report);
  }
}

// Plank on supports, incline below/above the friction angle, heavy stack, friction-held block,
// cylinder on a box, mesh and primitive boxes, harmonic stack at 0.9 and 1.1.
TEST(StabilityTest, HandMadeFamiliesMatchAnalyticTruth) {
  int checked = 0;
  for (const Case& c : AllCases(0)) {
    auto report = Check(c);
    ASSERT_TRUE(report.has_value()) << report.error().ToString();
    EXPECT_EQ(report->stable, c.expected_stable) << Describe(c, *report);
    if (!report->stable) {
      EXPECT_FALSE(report->reason.empty());
    }
    ++checked;
  }
  EXPECT_GE(checked, 22);
}

// The same box as a 12-triangle mesh and as a primitive gives the same verdict and motion.
TEST(StabilityTest, MeshBoxAndPrimitiveBoxAgree) {
  for (double offset : {-0.005, 0.005}) {
    auto primitive = Check(testing::BoxOnBox(offset, false));
    auto mesh = Check(testing::BoxOnBox(offset, true));
    ASSERT_TRUE(primitive && mesh);
    EXPECT_EQ(primitive->stable, mesh->stable);
    EXPECT_EQ(primitive->first_mover, mesh->first_mover);
    EXPECT_NEAR(primitive->simulated_time, mesh->simulated_time, 1e-9);
  }
}

// An overhanging top box is named as the first mover, with a reason and speeds.
TEST(StabilityTest, ReportsFirstMover) {
  auto report = Check(testing::BoxOnBox(0.01, false));
  ASSERT_TRUE(report.has_value());
  EXPECT_FALSE(report->stable);
  EXPECT_EQ(report->first_mover, 2);
  EXPECT_LT(report->simulated_time, 1.5);
  EXPECT_GT(report->steps, 0);
  auto stable = Check(testing::BoxOnBox(-0.01, false));
  ASSERT_TRUE(stable.has_value());
  EXPECT_TRUE(stable->stable);
  EXPECT_EQ(stable->first_mover, -1);
  EXPECT_DOUBLE_EQ(stable->simulated_time, 1.5);
  EXPECT_LT(stable->max_linear_speed, 0.05);
}

// Two runs of the same check are bit-identical.
TEST(StabilityTest, IsDeterministic) {
  const Case c = testing::RandomTower(7);
  auto a = Check(c);
  auto b = Check(c);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->stable, b->stable);
  EXPECT_EQ(a->steps, b->steps);
  EXPECT_EQ(a->realizations, b->realizations);
  EXPECT_EQ(a->max_linear_speed, b->max_linear_speed);
  EXPECT_EQ(a->max_angular_speed, b->max_angular_speed);
}

// Checks on two threads at once give the same results as serial checks.
TEST(StabilityTest, ParallelChecksMatchSerial) {
  std::vector<Case> cases;
  for (uint32_t seed = 20; seed < 28; ++seed)
    cases.push_back(testing::RandomTower(seed));
  std::vector<StabilityReport> serial;
  for (const Case& c : cases)
    serial.push_back(*Check(c));
  std::vector<StabilityReport> parallel(cases.size());
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t i = next++; i < cases.size(); i = next++)
      parallel[i] = *Check(cases[i]);
  };
  std::thread t1(work), t2(work);
  t1.join();
  t2.join();
  for (size_t i = 0; i < cases.size(); ++i) {
    EXPECT_EQ(serial[i].stable, parallel[i].stable);
    EXPECT_EQ(serial[i].steps, parallel[i].steps);
    EXPECT_EQ(serial[i].max_linear_speed, parallel[i].max_linear_speed);
  }
}

// A cancelled token stops a long check within a fraction of a second. The check must last well
// beyond the cancel: a five-course wall of 16 bricks over 60 s takes about 0.8 s here (the
// harmonic stack used before now ends in 35 ms, and raced the cancel at 30 ms).
TEST(StabilityTest, CancelStopsPromptly) {
  StabilityOptions options;
  options.simulated_time = 60.0;
  const Case c = testing::BrickWall(16, testing::WallRemoval::kNone, 5);
  CancelToken cancel;
  std::thread canceller([cancel] {
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    cancel.Cancel();
  });
  const auto start = std::chrono::steady_clock::now();
  auto report = Check(c, options, cancel);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  canceller.join();
  ASSERT_FALSE(report.has_value());
  EXPECT_EQ(report.error().code, ErrorCode::kCancelled);
  EXPECT_LT(seconds, 0.5);
}

// A check over its wall-time budget is undecided, not unstable, and says why; the fallbacks
// share the budget, so the whole check still ends within it.
TEST(StabilityTest, WatchdogEndsRunawayChecksUndecided) {
  StabilityOptions options;
  options.max_wall_time_s = 0.002;
  options.simulated_time = 30.0;
  const auto start = std::chrono::steady_clock::now();
  auto report = Check(testing::HarmonicStack(0.9), options);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(report.has_value());
  EXPECT_EQ(report->verdict, Verdict::kUndecided);
  EXPECT_FALSE(report->stable);
  EXPECT_EQ(report->first_mover, -1);
  EXPECT_NE(report->reason.find("could not decide"), std::string::npos) << report->reason;
  EXPECT_NE(report->reason.find("budget exceeded"), std::string::npos) << report->reason;
  EXPECT_LT(seconds, 0.5);
}

// A fallback that rescues a real integration: at BDF order 1 the falling 6-level tower needs
// about 310 steps, at order 5 (the first fallback) about 175. With a budget of 240 steps the
// first attempt runs out and the fallback decides, with the verdict physics gives.
TEST(StabilityTest, AFallbackDecidesWhatTheFirstAttemptCouldNot) {
  const testing::Case tower = testing::JengaTower(6, testing::JengaLevel::kOneSide, false);
  StabilityOptions options;
  options.bdf_max_order = 1;
  options.max_steps = 240;
  auto report = Check(tower, options);
  ASSERT_TRUE(report.has_value());
  EXPECT_EQ(report->verdict, Verdict::kUnstable) << report->reason;
  EXPECT_EQ(report->attempts, 2);
  EXPECT_EQ(report->fallback, "bdf_max_order=5");
  EXPECT_NE(report->reason.find("angular speed"), std::string::npos) << report->reason;
  options.max_fallbacks = 0;
  auto alone = Check(tower, options);
  ASSERT_TRUE(alone.has_value());
  EXPECT_EQ(alone->verdict, Verdict::kUndecided) << alone->reason;
  EXPECT_NE(alone->reason.find("budget exceeded"), std::string::npos) << alone->reason;
}

// A step budget that every attempt exceeds: the check tries the configuration as given and then
// each fallback, names every failure, and stays undecided, never unstable. Without fallbacks it
// tries once. A budget large enough decides on the first attempt.
TEST(StabilityTest, FallbacksAreTriedBeforeUndecided) {
  const testing::Case tower = testing::HarmonicStack(0.5);
  StabilityOptions options;
  options.max_steps = 3;
  auto report = Check(tower, options);
  ASSERT_TRUE(report.has_value());
  EXPECT_EQ(report->verdict, Verdict::kUndecided);
  const int tries = 1 + static_cast<int>(StabilityFallbacks().size());
  EXPECT_EQ(report->attempts, tries);
  // The step budget stops CPodes itself (its mxstep), or the check at its next check time.
  EXPECT_EQ(report->reason.rfind("could not decide (as given: ", 0), 0u) << report->reason;
  for (const StabilityFallback& f : StabilityFallbacks())
    EXPECT_NE(report->reason.find(std::string("; ") + f.name + ": "), std::string::npos)
        << report->reason;
  EXPECT_GT(report->steps, 0);  // the attempts' cost is counted even though each one failed
  EXPECT_TRUE(report->fallback.empty());

  options.max_fallbacks = 0;
  auto once = Check(tower, options);
  ASSERT_TRUE(once.has_value());
  EXPECT_EQ(once->verdict, Verdict::kUndecided);
  EXPECT_EQ(once->attempts, 1);
  EXPECT_LT(once->steps, report->steps);

  auto decided = Check(tower, StabilityOptions{});
  ASSERT_TRUE(decided.has_value());
  EXPECT_EQ(decided->verdict, Verdict::kStable) << decided->reason;
  EXPECT_TRUE(decided->stable);
  EXPECT_EQ(decided->attempts, 1);
  EXPECT_TRUE(decided->fallback.empty());
}

// Bad options are rejected by field pointer before any simulation.
TEST(StabilityTest, RejectsBadOptions) {
  StabilityOptions options;
  options.simulated_time = -1;
  options.contact_sink = 0;
  auto report = Check(testing::BoxOnBox(0, false), options);
  ASSERT_FALSE(report.has_value());
  EXPECT_EQ(report.error().code, ErrorCode::kInvalidArgument);
  std::vector<std::string> pointers;
  for (const FieldViolation& v : report.error().violations)
    pointers.push_back(v.pointer);
  EXPECT_NE(std::find(pointers.begin(), pointers.end(), "/stability/simulated_time"),
            pointers.end());
  EXPECT_NE(std::find(pointers.begin(), pointers.end(), "/stability/contact_sink"), pointers.end());
}

// A plank tipping off its one support is caught during the settle by the drive test, and gets the
// verdict the full settle gives, well before settle_time; a stable plank runs to the end.
TEST(StabilityTest, DriveTestEndsTheSettleOfTippingBodies) {
  StabilityOptions full_settle;
  full_settle.settle_drive_accel = 0;
  auto slow = Check(testing::PlankOnSupports(1), full_settle);
  auto fast = Check(testing::PlankOnSupports(1));
  ASSERT_TRUE(slow.has_value() && fast.has_value());
  EXPECT_FALSE(slow->stable);
  EXPECT_FALSE(fast->stable);
  EXPECT_GT(slow->simulated_time, full_settle.settle_time);
  EXPECT_LT(fast->simulated_time, 0.5 * full_settle.settle_time);
  EXPECT_LT(fast->realizations, slow->realizations);
  auto stable = Check(testing::PlankOnSupports(0));
  ASSERT_TRUE(stable.has_value());
  EXPECT_TRUE(stable->stable);
  EXPECT_DOUBLE_EQ(stable->simulated_time, 1.5);
}

// The settle and integrator options are range-checked like the others.
TEST(StabilityTest, RejectsBadSettleAndIntegratorOptions) {
  StabilityOptions options;
  options.settle_hunt_crossley = -1;
  options.settle_drive_accel = std::nan("");
  options.bdf_max_order = 6;
  auto ok = options.Validate("/s");
  ASSERT_FALSE(ok.has_value());
  std::vector<std::string> pointers;
  for (const FieldViolation& v : ok.error().violations)
    pointers.push_back(v.pointer);
  for (const char* field :
       {"/s/settle_hunt_crossley", "/s/settle_drive_accel", "/s/bdf_max_order"}) {
    EXPECT_NE(std::find(pointers.begin(), pointers.end(), field), pointers.end()) << field;
  }
}

// A configuration with only fixed bodies (or none) is trivially stable.
TEST(StabilityTest, EmptyConfigurationIsStable) {
  Case c = testing::BoxOnIncline(0.5);
  c.mask = 0;
  auto report = Check(c);
  ASSERT_TRUE(report.has_value());
  EXPECT_TRUE(report->stable);
}

// The real ASAP beam assembly (overlapping CAD meshes, decomposed into convex pieces) gets a
// verdict in bounded time: the frame stands, with the base free on the ground or welded.
TEST(StabilityTest, AsapBeamAssemblyStands) {
  for (const char* name : {"asap_beam.json", "asap_beam_fixed_base.json"}) {
    auto scene = LoadExample(name);
    ASSERT_TRUE(scene.has_value()) << scene.error().ToString();
    ASSERT_EQ(scene->bodies.size(), 5u);
    auto geometry = BuildSceneGeometry(*scene);
    ASSERT_TRUE(geometry.has_value()) << geometry.error().ToString();
    auto report = CheckStability(*scene, **geometry, scene->MovableMask(), StabilityOptions{});
    ASSERT_TRUE(report.has_value()) << report.error().ToString();
    EXPECT_TRUE(report->stable) << name << ": " << report->reason;
    EXPECT_LT(report->wall_time, 60.0);
  }
}

// Without its posts the top beams fall: removing a post (body 2) leaves beam 0 unsupported.
TEST(StabilityTest, AsapBeamWithoutPostFalls) {
  auto scene = LoadExample("asap_beam.json");
  ASSERT_TRUE(scene.has_value()) << scene.error().ToString();
  auto geometry = BuildSceneGeometry(*scene);
  ASSERT_TRUE(geometry.has_value());
  const uint64_t mask = scene->MovableMask() & ~(uint64_t{1} << scene->IndexOf(2));
  auto report = CheckStability(*scene, **geometry, mask, StabilityOptions{});
  ASSERT_TRUE(report.has_value());
  EXPECT_FALSE(report->stable);
  EXPECT_EQ(report->first_mover, 0);
}

// Two box-on-box stacks 1 m apart, the far one shifted so that its top box tips when `tips`.
Scene TwoStacks(bool tips) {
  Scene scene;
  scene.name = "two stacks";
  const Eigen::Vector3d cube(0.1, 0.1, 0.1);
  scene.bodies.push_back(testing::MakeBox(1, cube, Eigen::Vector3d(0, 0, 0.05)));
  scene.bodies.push_back(testing::MakeBox(2, cube, Eigen::Vector3d(0.02, 0, 0.15)));
  scene.bodies.push_back(testing::MakeBox(3, cube, Eigen::Vector3d(1, 0, 0.05)));
  scene.bodies.push_back(
      testing::MakeBox(4, cube, Eigen::Vector3d(1 + (tips ? 0.06 : -0.02), 0, 0.15)));
  return scene;
}

// Bodies that touch nothing of each other are checked as separate islands: the verdict and the
// counters of a configuration are those of its islands checked alone, and a stable check always
// ends at T (a restart never skips ahead).
TEST(StabilityTest, IslandsAreCheckedApart) {
  for (bool tips : {false, true}) {
    const Scene scene = TwoStacks(tips);
    auto geometry = BuildSceneGeometry(scene);
    ASSERT_TRUE(geometry.has_value());
    auto both = CheckStability(scene, **geometry, 0b1111, StabilityOptions{});
    auto near = CheckStability(scene, **geometry, 0b0011, StabilityOptions{});
    auto far = CheckStability(scene, **geometry, 0b1100, StabilityOptions{});
    ASSERT_TRUE(both.has_value() && near.has_value() && far.has_value());
    EXPECT_TRUE(near->stable) << near->reason;
    EXPECT_DOUBLE_EQ(near->simulated_time, StabilityOptions{}.simulated_time);
    EXPECT_EQ(far->stable, !tips) << far->reason;
    EXPECT_EQ(both->stable, !tips);
    EXPECT_EQ(both->realizations, near->realizations + far->realizations);
    EXPECT_EQ(both->steps, near->steps + far->steps);
    if (tips) {
      EXPECT_EQ(both->first_mover, 4);
      EXPECT_EQ(both->reason, far->reason);
    } else {
      EXPECT_DOUBLE_EQ(both->simulated_time, StabilityOptions{}.simulated_time);
    }
  }
}

// Islands: one that falls decides the configuration even when another could not be decided;
// an undecided island with the others stable leaves the whole undecided.
TEST(StabilityTest, UndecidedIslandDoesNotHideAFall) {
  for (bool tips : {false, true}) {
    const Scene scene = TwoStacks(tips);
    auto geometry = BuildSceneGeometry(scene);
    ASSERT_TRUE(geometry.has_value());
    StabilityOptions options;
    options.max_steps = 3;  // too few for the first island's settle
    options.max_fallbacks = 0;
    options.statics_certificate = 0;  // the simulated islands are under test
    auto near = CheckStability(scene, **geometry, 0b0011, options);
    ASSERT_TRUE(near.has_value());
    ASSERT_EQ(near->verdict, Verdict::kUndecided);
    // The tipping stack falls within its first steps, before any budget.
    auto far = CheckStability(scene, **geometry, 0b1100, options);
    auto both = CheckStability(scene, **geometry, 0b1111, options);
    ASSERT_TRUE(far.has_value() && both.has_value());
    if (far->verdict == Verdict::kUnstable) {
      EXPECT_EQ(both->verdict, Verdict::kUnstable) << both->reason;
      EXPECT_EQ(both->first_mover, far->first_mover);
    } else {
      EXPECT_EQ(both->verdict, Verdict::kUndecided) << both->reason;
      EXPECT_EQ(both->reason, near->reason);
    }
    EXPECT_EQ(both->attempts, 2);
  }
}

// A ball resting on a box (sphere-polytope contact).
Scene BallOnBox() {
  Scene scene;
  scene.name = "balls";
  scene.bodies.push_back(
      testing::MakeBox(1, Eigen::Vector3d(0.1, 0.1, 0.1), Eigen::Vector3d(0, 0, 0.05)));
  Body ball =
      testing::MakeBox(2, Eigen::Vector3d(0.06, 0.06, 0.06), Eigen::Vector3d(0.001, 0, 0.13));
  const double r = 0.03;
  ball.shape = SphereShape{r};
  ball.mass_properties.mass = 500 * 4.0 / 3.0 * M_PI * r * r * r;
  ball.mass_properties.I_Bcm =
      Eigen::Matrix3d::Identity() * 0.4 * ball.mass_properties.mass * r * r;
  scene.bodies.push_back(ball);
  return scene;
}

// The Newton matrices come from the check's own model of the equations of motion; differencing
// the Simbody system itself, with the same increments, gives the same columns, on every kind of
// contact (box faces and edges, cylinders, meshes, balls, fixed bodies, the ground, the settle
// damper and after it), and the audit changes nothing in the check.
TEST(StabilityTest, NewtonMatrixModelMatchesSimbody) {
  std::vector<Case> cases = AllCases(6, 7);
  cases.push_back({"balls", "ball on box", BallOnBox(), 0b11, false, 0.0});
  for (const char* name : {"experiment4.json", "asap_beam.json"}) {
    auto scene = LoadExample(name);
    ASSERT_TRUE(scene.has_value()) << scene.error().ToString();
    cases.push_back({"example", name, *scene, scene->MovableMask(), true, 0.0});
  }
  double worst = 0.0;
  int64_t compared = 0;
  // Both starts: at the static sinks (few Newton matrices) and one sink per level (the contacts
  // overloaded at first, so more matrices over deeper contacts).
  for (int equilibrium : {1, 0}) {
    StabilityOptions options;
    options.equilibrium_preload = equilibrium;
    for (const Case& c : cases) {
      auto geometry = BuildSceneGeometry(c.scene);
      ASSERT_TRUE(geometry.has_value()) << geometry.error().ToString();
      auto plain = CheckStability(c.scene, **geometry, c.mask, options);
      JacobianAudit audit;
      auto audited = CheckStabilityAudited(c.scene, **geometry, c.mask, options, &audit);
      ASSERT_TRUE(plain.has_value() && audited.has_value()) << c.family << " " << c.name;
      const std::string what =
          c.family + " " + c.name + " equilibrium_preload=" + std::to_string(equilibrium);
      EXPECT_EQ(audited->stable, plain->stable) << what;
      EXPECT_EQ(audited->steps, plain->steps) << what;
      EXPECT_EQ(audited->realizations, plain->realizations) << what;
      EXPECT_EQ(audited->jacobians, plain->jacobians) << what;
      EXPECT_EQ(audit.compared, plain->jacobians) << what;
      EXPECT_EQ(audit.fallbacks, 0) << what;
      EXPECT_EQ(plain->jacobian_realizations, 0) << what;
      EXPECT_LT(audit.max_error, 1e-3) << what;
      worst = std::max(worst, audit.max_error);
      compared += audit.compared;
    }
  }
  EXPECT_GT(compared, 100);
  std::printf("%lld Newton matrices compared, largest column difference %.2g\n",
              static_cast<long long>(compared), worst);
}

}  // namespace
}  // namespace dismantle
