// The targetless RRT with OMPL 1.5.2 (research/motion_planning.md §0, §4.2, §5):
// - geometric::RRT (OMPL's TRRT is Transition-based RRT, another algorithm) with a
//   GoalSampleableRegion "the body's box is clear of the rest" that samples escape states (goal
//   bias) and keeps the default threshold (GoalRegion is satisfied only when distance <
//   threshold);
// - SO(3) subspace weight 2 * radius: OMPL's SO(3) distance is half the rotation angle, so the
//   SE(3) distance is |dp| + radius * angle, a bound on any point's displacement, and the
//   validity resolution is set in those length units (the default metric tunnels through walls);
// - states must keep half a resolution of clearance (an FCL distance query bounded by it), which
//   makes the discrete motion check sound; a collide-only check let 1 of 2 cage paths through a
//   sub-resolution graze that the fine re-check then rejected;
// - orientations sampled around the start orientation first, then uniformly;
// - reproducible per call: ompl::RNG::setSeed works only before the first RNG exists, so the
//   planner, the sampler, the goal and the simplifier each get a local seed derived from the
//   options' seed (setLocalSeed), and the budgets end on a sample count unless the wall-time
//   limit comes first;
// - exact solutions only (APPROXIMATE_SOLUTION is the closest node, not an escape), re-validated
//   at a quarter of the resolution, then simplified and re-validated again.

#include "core/motion/rrt_escape.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <ompl/base/PlannerTerminationCondition.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/StateSampler.h>
#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/base/spaces/SE3StateSpace.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRT.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

namespace dismantle {
namespace {

namespace ob = ompl::base;
namespace og = ompl::geometric;

Pose ToPose(const ob::State* state) {
  const auto* s = state->as<ob::SE3StateSpace::StateType>();
  const auto& r = s->rotation();
  Pose X;
  X.p = Eigen::Vector3d(s->getX(), s->getY(), s->getZ());
  X.q = Eigen::Quaterniond(r.w, r.x, r.y, r.z).normalized();
  return X;
}

void FromPose(const Pose& X, ob::State* state) {
  auto* s = state->as<ob::SE3StateSpace::StateType>();
  s->setXYZ(X.p.x(), X.p.y(), X.p.z());
  const Eigen::Quaterniond q = X.q.normalized();
  s->rotation().w = q.w();
  s->rotation().x = q.x();
  s->rotation().y = q.y();
  s->rotation().z = q.z();
}

// Shared by the sampler and the goal of one attempt.
struct Attempt {
  const CollisionWorld* world = nullptr;
  Eigen::Vector3d lo, hi;  // position bounds
  Eigen::Quaterniond q_start;
  double orientation_stddev = 0.0;  // 0: uniform on SO(3)
  double margin = 0.0;
  std::atomic<int64_t> samples{0};
  uint32_t seed = 1;
  std::atomic<uint32_t> sampler_count{0};
};

Eigen::Quaterniond SampleRotation(ompl::RNG& rng, const Attempt& a) {
  if (a.orientation_stddev <= 0.0) {
    double v[4];
    rng.quaternion(v);  // (x, y, z, w)
    return Eigen::Quaterniond(v[3], v[0], v[1], v[2]).normalized();
  }
  const Eigen::Vector3d w(rng.gaussian(0.0, a.orientation_stddev),
                          rng.gaussian(0.0, a.orientation_stddev),
                          rng.gaussian(0.0, a.orientation_stddev));
  const double angle = w.norm();
  const Eigen::Quaterniond dq = angle > 1e-15
                                    ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle))
                                    : Eigen::Quaterniond::Identity();
  return (a.q_start * dq).normalized();
}

// Positions uniform in the bounds, orientations per the attempt, from a locally seeded RNG.
class EscapeSampler final : public ob::StateSampler {
 public:
  EscapeSampler(const ob::StateSpace* space, Attempt* attempt)
      : ob::StateSampler(space), attempt_(attempt) {
    rng_.setLocalSeed(attempt->seed * 7919u + 17u * attempt->sampler_count.fetch_add(1) + 1u);
  }
  void sampleUniform(ob::State* state) override {
    attempt_->samples.fetch_add(1, std::memory_order_relaxed);
    Pose X;
    for (int k = 0; k < 3; ++k)
      X.p[k] = rng_.uniformReal(attempt_->lo[k], attempt_->hi[k]);
    X.q = SampleRotation(rng_, *attempt_);
    FromPose(X, state);
  }
  void sampleUniformNear(ob::State* state, const ob::State* near, double distance) override {
    Pose X = ToPose(near);
    for (int k = 0; k < 3; ++k) {
      X.p[k] = std::clamp(X.p[k] + rng_.uniformReal(-distance, distance), attempt_->lo[k],
                          attempt_->hi[k]);
    }
    FromPose(X, state);
  }
  void sampleGaussian(ob::State* state, const ob::State* mean, double stddev) override {
    Pose X = ToPose(mean);
    for (int k = 0; k < 3; ++k) {
      X.p[k] = std::clamp(X.p[k] + rng_.gaussian(0.0, stddev), attempt_->lo[k], attempt_->hi[k]);
    }
    FromPose(X, state);
  }

 private:
  Attempt* attempt_;
};

// "The body's box is outside the box of the rest grown by the margin", sampleable.
class EscapeGoal final : public ob::GoalSampleableRegion {
 public:
  EscapeGoal(const ob::SpaceInformationPtr& si, Attempt* attempt)
      : ob::GoalSampleableRegion(si), attempt_(attempt) {
    rng_.setLocalSeed(attempt->seed * 104729u + 3u);
  }
  // 0 when clear; otherwise the smallest overlap of the two boxes along an axis.
  double distanceGoal(const ob::State* state) const override {
    const Pose X = ToPose(state);
    if (attempt_->world->IsClear(X, attempt_->margin)) return 0.0;
    const WorldBox m = attempt_->world->MoverBox(X);
    const WorldBox& r = attempt_->world->obstacles_box();
    double best = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) {
      best = std::min(best, std::min(r.hi[k] + attempt_->margin - m.lo[k],
                                     m.hi[k] - (r.lo[k] - attempt_->margin)));
    }
    return std::max(best, 1e-9);
  }
  void sampleGoal(ob::State* state) const override {
    std::lock_guard<std::mutex> lock(mutex_);
    attempt_->samples.fetch_add(1, std::memory_order_relaxed);
    Pose X;
    // Rejection sampling for a clear, valid pose; the last try is used if none is found.
    for (int tries = 0; tries < 100; ++tries) {
      for (int k = 0; k < 3; ++k)
        X.p[k] = rng_.uniformReal(attempt_->lo[k], attempt_->hi[k]);
      X.q = SampleRotation(rng_, *attempt_);
      if (attempt_->world->IsClear(X, attempt_->margin) && !attempt_->world->Collides(X)) break;
    }
    FromPose(X, state);
  }
  unsigned int maxSampleCount() const override { return 1u << 30; }

 private:
  Attempt* attempt_;
  mutable ompl::RNG rng_;
  mutable std::mutex mutex_;
};

// RRT whose goal-bias coin comes from a local seed.
class SeededRrt final : public og::RRT {
 public:
  SeededRrt(const ob::SpaceInformationPtr& si, uint32_t seed) : og::RRT(si) {
    rng_.setLocalSeed(seed);
  }
};

class SeededSimplifier final : public og::PathSimplifier {
 public:
  SeededSimplifier(const ob::SpaceInformationPtr& si, uint32_t seed) : og::PathSimplifier(si) {
    rng_.setLocalSeed(seed);
  }
};

std::vector<Pose> ToPoses(const og::PathGeometric& path) {
  std::vector<Pose> out;
  for (size_t i = 0; i < path.getStateCount(); ++i)
    out.push_back(ToPose(path.getState(i)));
  return out;
}

void QuietOmpl() {
  static std::once_flag once;
  std::call_once(once, [] {
    ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
  });
}

}  // namespace

double PoseDistance(const Pose& a, const Pose& b, double radius) {
  return (b.p - a.p).norm() + radius * a.q.angularDistance(b.q);
}

Pose InterpolatePose(const Pose& a, const Pose& b, double u) {
  return Pose{a.p + u * (b.p - a.p), a.q.slerp(u, b.q).normalized()};
}

bool PathIsCollisionFree(const CollisionWorld& world, const std::vector<Pose>& path, double step,
                         double skip) {
  const double radius = world.mover_radius();
  for (size_t i = 0; i + 1 < path.size(); ++i) {
    const double d = PoseDistance(path[i], path[i + 1], radius);
    const int n = std::max(1, static_cast<int>(std::ceil(d / step)));
    for (int j = i == 0 ? 0 : 1; j <= n; ++j) {
      if (i == 0 && j * d / n < skip) continue;
      if (world.Collides(InterpolatePose(path[i], path[i + 1], static_cast<double>(j) / n))) {
        return false;
      }
    }
  }
  return true;
}

Result<RrtOutcome> PlanEscapeRrt(const CollisionWorld& world, const RemovalOptions& options,
                                 const std::vector<Eigen::Vector3d>& separations,
                                 const CancelToken& cancel) {
  QuietOmpl();
  RrtOutcome out;
  const Pose X0 = world.X_WB_start();
  const double tol = options.contact_tolerance;

  // The tree's states keep a clearance of half the resolution, so that the discrete motion
  // check is exact: consecutive checked poses are at most one resolution apart (OMPL's SE(3)
  // distance with the SO(3) weight is a bound on point displacement), so every pose between them
  // is within half a resolution of a checked pose that is at least that far from everything.
  const double clearance = 0.5 * options.rrt_resolution;
  // Leave the start contacts by a short straight move (touching counts as a collision): the
  // contact tolerance plus twice the clearance.
  Pose X_start = X0;
  if (!world.HasClearance(X0, clearance)) {
    bool separated = false;
    const double lift = tol + 2.0 * clearance;
    for (const Eigen::Vector3d& d : separations) {
      const Pose X{X0.p + lift * d, X0.q};
      if (world.HasClearance(X, clearance) &&
          PathIsCollisionFree(world, {X0, X}, 0.25 * options.rrt_resolution, tol)) {
        X_start = X;
        separated = true;
        break;
      }
    }
    if (!separated) {
      out.reason = "the body cannot leave its start contacts in any candidate direction";
      return out;
    }
  }
  if (world.obstacles_box().empty() || world.IsClear(X_start, options.clearance_margin)) {
    out.found = true;
    out.path = {X0, X_start};
    return out;
  }

  const double radius = std::max(world.mover_radius(), 1e-9);
  const WorldBox& rest = world.obstacles_box();
  const WorldBox start_box = world.MoverBox(X0);
  const double grow = 2.0 * radius + 2.0 * options.clearance_margin;
  const Eigen::Vector3d lo = rest.lo.cwiseMin(start_box.lo).array() - grow;
  const Eigen::Vector3d hi = rest.hi.cwiseMax(start_box.hi).array() + grow;

  const auto t0 = std::chrono::steady_clock::now();
  const auto deadline = t0 + std::chrono::duration<double>(options.rrt_time_limit_s);
  // Restarts: RRT run times are heavy-tailed (one cage seed in ten spent 200k samples in one
  // tree), so each phase runs trees of at most rrt_restart_samples, each with its own seed.
  // Phase 0 samples orientations near the start one, phase 1 uniformly.
  const bool near_phase = options.rrt_orientation_stddev > 0.0;
  const int64_t phase0_samples =
      near_phase ? static_cast<int64_t>(options.rrt_near_start_share * options.rrt_max_samples) : 0;
  const auto phase0_deadline =
      t0 +
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(
          near_phase ? options.rrt_near_start_share * options.rrt_time_limit_s : 0.0));
  const int64_t restart = std::max<int64_t>(1, options.rrt_restart_samples);
  int64_t used_total = 0;
  int trees[2] = {0, 0};
  int rejected = 0;

  try {
    for (uint32_t attempt_index = 0;; ++attempt_index) {
      if (cancel.cancelled()) return Fail(ErrorCode::kCancelled, "removal planning cancelled");
      const auto now = std::chrono::steady_clock::now();
      const int phase = (used_total < phase0_samples && now < phase0_deadline) ? 0 : 1;
      const int64_t phase_end = phase == 0 ? phase0_samples : options.rrt_max_samples;
      const int64_t budget = std::min(restart, phase_end - used_total);
      const auto attempt_deadline = phase == 0 ? phase0_deadline : deadline;
      if (budget <= 0 || now >= attempt_deadline) break;
      ++out.attempts;
      ++trees[phase];
      Attempt attempt;
      attempt.world = &world;
      attempt.lo = lo;
      attempt.hi = hi;
      attempt.q_start = X0.q;
      attempt.orientation_stddev = phase == 0 ? options.rrt_orientation_stddev : 0.0;
      attempt.margin = options.clearance_margin;
      attempt.seed = options.seed * 2654435761u + attempt_index * 97u;

      auto space = std::make_shared<ob::SE3StateSpace>();
      ob::RealVectorBounds bounds(3);
      for (int k = 0; k < 3; ++k) {
        bounds.setLow(k, lo[k]);
        bounds.setHigh(k, hi[k]);
      }
      space->setBounds(bounds);
      space->setSubspaceWeight(1, 2.0 * radius);
      space->setStateSamplerAllocator([&attempt](const ob::StateSpace* s) -> ob::StateSamplerPtr {
        return std::make_shared<EscapeSampler>(s, &attempt);
      });

      og::SimpleSetup ss(space);
      const ob::SpaceInformationPtr si = ss.getSpaceInformation();
      // A raw pointer: the checker is kept by `si` itself, so a shared_ptr here would be a
      // cycle that leaked the whole space information with every attempt (LeakSanitizer).
      const ob::SpaceInformation* info = si.get();
      ss.setStateValidityChecker([&world, info, clearance](const ob::State* s) {
        return info->satisfiesBounds(s) && world.HasClearance(ToPose(s), clearance);
      });
      ob::ScopedState<ob::SE3StateSpace> start(space);
      FromPose(X_start, start.get());
      ss.setStartState(start);
      ss.setGoal(std::make_shared<EscapeGoal>(si, &attempt));
      auto rrt = std::make_shared<SeededRrt>(si, attempt.seed + 11u);
      rrt->setRange(options.rrt_range);
      rrt->setGoalBias(options.rrt_goal_bias);
      ss.setPlanner(rrt);
      ss.setup();
      si->setStateValidityCheckingResolution(
          std::min(1.0, options.rrt_resolution / space->getMaximumExtent()));

      ob::PlannerTerminationCondition ptc([&] {
        return attempt.samples.load(std::memory_order_relaxed) >= budget ||
               std::chrono::steady_clock::now() >= attempt_deadline || cancel.cancelled();
      });
      const ob::PlannerStatus status = ss.solve(ptc);
      const int64_t used = attempt.samples.load();
      out.samples += used;
      used_total += used;
      if (cancel.cancelled()) return Fail(ErrorCode::kCancelled, "removal planning cancelled");
      if (status != ob::PlannerStatus::EXACT_SOLUTION) continue;
      og::PathGeometric path = ss.getSolutionPath();
      const double fine = 0.25 * options.rrt_resolution;
      std::vector<Pose> raw = ToPoses(path);
      const bool moved_off = X_start.p != X0.p;
      if (moved_off) raw.insert(raw.begin(), X0);
      if (!PathIsCollisionFree(world, raw, fine, tol)) {
        ++rejected;
        continue;
      }
      out.found = true;
      out.path = std::move(raw);
      if (options.simplify) {
        SeededSimplifier simplifier(si, attempt.seed + 23u);
        simplifier.reduceVertices(path);
        simplifier.shortcutPath(path);
        simplifier.reduceVertices(path);
        std::vector<Pose> simple = ToPoses(path);
        if (moved_off) simple.insert(simple.begin(), X0);
        if (PathIsCollisionFree(world, simple, fine, tol) &&
            world.IsClear(simple.back(), options.clearance_margin)) {
          out.path = std::move(simple);
        }
      }
      return out;
    }
  } catch (const std::exception& e) {
    return Fail(ErrorCode::kInternal, std::string("OMPL failed: ") + e.what());
  }
  out.reason = "targetless RRT: no escape in " + std::to_string(out.samples) + " samples (" +
               std::to_string(trees[0]) + " trees with near-start orientations, " +
               std::to_string(trees[1]) + " with uniform ones";
  if (rejected > 0) out.reason += ", " + std::to_string(rejected) + " paths failed the re-check";
  out.reason += ")";
  return out;
}

}  // namespace dismantle
