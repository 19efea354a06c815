// Straight-line removal (discrete checks stepped by the FCL distance: FCL's continuous collision
// called 66 of 200 blocked cage directions free, research §0.4), the RRT fallback, and removal
// sequences.

#include "core/motion/removal.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <climits>
#include <cmath>
#include <exception>
#include <string>
#include <utility>
#include <vector>

#include "core/motion/rrt_escape.h"

namespace dismantle {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Travel along unit d after which the box `m` is outside `rest` grown by `margin`.
double TravelToClear(const WorldBox& m, const WorldBox& rest, const Eigen::Vector3d& d,
                     double margin) {
  if (rest.empty()) return margin;
  double best = kInf;
  for (int k = 0; k < 3; ++k) {
    if (d[k] > 1e-12) {
      best = std::min(best, std::max(0.0, (rest.hi[k] + margin - m.lo[k]) / d[k]));
    } else if (d[k] < -1e-12) {
      best = std::min(best, std::max(0.0, (m.hi[k] - (rest.lo[k] - margin)) / -d[k]));
    }
  }
  // A tiny extra so that the final box is strictly outside.
  return best + 1e-9;
}

bool Near(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double cos_limit) {
  return a.dot(b) > cos_limit;
}

// Times along a path at the nominal speed, and its length (|dp| + radius * angle).
void TimePath(const std::vector<Pose>& poses, double radius, double speed, RemovalResult* out) {
  out->path.clear();
  double s = 0.0;
  for (size_t i = 0; i < poses.size(); ++i) {
    if (i > 0) s += PoseDistance(poses[i - 1], poses[i], radius);
    out->path.push_back(TimedPose{s / speed, poses[i]});
  }
  out->length = s;
}

void Union(const std::vector<int>& ids, std::vector<int>* into) {
  for (int id : ids) {
    if (std::find(into->begin(), into->end(), id) == into->end()) into->push_back(id);
  }
}

}  // namespace

const char* RemovalMethodName(RemovalMethod method) {
  return method == RemovalMethod::kRrt ? "rrt" : "straight";
}

Result<bool> RemovalOptions::Validate(const std::string& prefix) const {
  auto nonneg = [&](double v, const char* name) -> Result<bool> {
    if (!(v >= 0.0) || !std::isfinite(v)) return FailField(prefix + "/" + name, "must be >= 0");
    return true;
  };
  for (auto [v, name] :
       {std::pair{contact_tolerance, "contact_tolerance"},
        std::pair{clearance_margin, "clearance_margin"}, std::pair{step, "step"},
        std::pair{rrt_range, "rrt_range"}, std::pair{rrt_resolution, "rrt_resolution"},
        std::pair{rrt_orientation_stddev, "rrt_orientation_stddev"}}) {
    if (auto ok = nonneg(v, name); !ok) return ok;
  }
  if (hemisphere_samples < 0 || hemisphere_samples > 100000) {
    return FailField(prefix + "/hemisphere_samples", "must be in [0, 100000]");
  }
  if (!(rrt_time_limit_s >= 0.0) || rrt_time_limit_s > 86400.0) {
    return FailField(prefix + "/rrt_time_limit_s", "must be in [0, 86400]");
  }
  if (rrt_max_samples < 0) return FailField(prefix + "/rrt_max_samples", "must be >= 0");
  if (rrt_restart_samples < 1) return FailField(prefix + "/rrt_restart_samples", "must be >= 1");
  if (!(rrt_goal_bias >= 0.0 && rrt_goal_bias <= 1.0)) {
    return FailField(prefix + "/rrt_goal_bias", "must be in [0, 1]");
  }
  if (!(rrt_near_start_share >= 0.0 && rrt_near_start_share <= 1.0)) {
    return FailField(prefix + "/rrt_near_start_share", "must be in [0, 1]");
  }
  if (!(nominal_speed > 0.0) || !std::isfinite(nominal_speed)) {
    return FailField(prefix + "/nominal_speed", "must be > 0");
  }
  return true;
}

RemovalOptions ResolveOptions(const CollisionWorld& world, const RemovalOptions& options) {
  RemovalOptions r = options;
  const double median = world.median_body_size();
  const double size = world.mover_size();
  if (r.contact_tolerance <= 0.0) r.contact_tolerance = std::max(1e-3 * median, 1e-5);
  if (r.clearance_margin <= 0.0) {
    r.clearance_margin = std::max(0.02 * size, 2.0 * r.contact_tolerance);
  }
  if (r.step <= 0.0) r.step = std::max(0.005 * median, 1e-6);
  if (r.rrt_range <= 0.0) r.rrt_range = 0.12 * size;
  if (r.rrt_resolution <= 0.0) r.rrt_resolution = 0.005 * size;
  return r;
}

std::vector<Eigen::Vector3d> CandidateDirections(const CollisionWorld& world,
                                                 const RemovalOptions& resolved,
                                                 std::vector<BlockedDirection>* skipped) {
  std::vector<Eigen::Vector3d> out;
  const double same = std::cos(0.5 * M_PI / 180.0);
  auto add = [&](const Eigen::Vector3d& d) {
    for (const Eigen::Vector3d& e : out) {
      if (Near(d, e, same)) return;
    }
    out.push_back(d);
  };
  if (resolved.canonical_axes) {
    for (const Eigen::Vector3d& d :
         {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(-1, 0, 0),
          Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, -1, 0), Eigen::Vector3d(0, 0, -1)}) {
      add(d);
    }
  }
  const std::vector<StartContact> contacts = world.StartContacts(resolved.contact_tolerance);
  if (resolved.contact_directions) {
    for (const StartContact& c : contacts) {
      for (const Eigen::Vector3d& n : c.n_W)
        add(-n);
    }
  }
  // Fibonacci directions on the upper hemisphere, skipping those that point into a body in
  // contact (by more than ~6 degrees: mesh contact normals are noisy).
  const int count = resolved.hemisphere_samples;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < count; ++i) {
    const double z = 1.0 - (i + 0.5) / count;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const Eigen::Vector3d d(r * std::cos(golden * i), r * std::sin(golden * i), z);
    BlockedDirection blocked;
    for (const StartContact& c : contacts) {
      for (const Eigen::Vector3d& n : c.n_W) {
        if (d.dot(n) > 0.1) {
          if (c.body_id < 0) {
            blocked.ground = true;
          } else if (std::find(blocked.blocked_by.begin(), blocked.blocked_by.end(), c.body_id) ==
                     blocked.blocked_by.end()) {
            blocked.blocked_by.push_back(c.body_id);
          }
          break;
        }
      }
    }
    if (blocked.ground || !blocked.blocked_by.empty()) {
      if (skipped != nullptr) {
        blocked.direction = d;
        blocked.skipped = true;
        std::sort(blocked.blocked_by.begin(), blocked.blocked_by.end());
        skipped->push_back(std::move(blocked));
      }
      continue;
    }
    add(d);
  }
  return out;
}

LineCheck CheckStraightLine(const CollisionWorld& world, const Eigen::Vector3d& direction,
                            const RemovalOptions& resolved, const std::function<bool()>& abort) {
  LineCheck out;
  const Eigen::Vector3d d = direction.normalized();
  out.blocked.direction = d;
  const Pose X0 = world.X_WB_start();
  const double clear = std::max(
      TravelToClear(world.MoverBox(X0), world.obstacles_box(), d, resolved.clearance_margin),
      resolved.contact_tolerance);
  // The first contact tolerance is not checked (see the contact policy in removal.h).
  double s = resolved.contact_tolerance;
  for (;;) {
    if (abort && abort()) {
      out.blocked.travel = -1.0;
      return out;
    }
    const Pose X{X0.p + s * d, X0.q};
    const double distance = world.Distance(X, 0.5 * resolved.step);
    if (distance <= 1e-3 * resolved.step) {
      CollisionHits hits;
      if (world.Collides(X, &hits)) {
        out.blocked.blocked_by = hits.body_ids;
        out.blocked.ground = hits.ground;
        out.blocked.travel = s;
        return out;
      }
    }
    if (s >= clear) {
      out.free = true;
      out.length = clear;
      return out;
    }
    s = std::min(s + std::max(distance, resolved.step), clear);
  }
}

Result<RemovalResult> PlanRemoval(const CollisionWorld& world, const RemovalOptions& options,
                                  TaskRunner& runner, const CancelToken& cancel) {
  if (auto ok = options.Validate("/options"); !ok) return tl::unexpected(ok.error());
  const auto t0 = std::chrono::steady_clock::now();
  const RemovalOptions resolved = ResolveOptions(world, options);
  RemovalResult result;
  result.body = world.mover_id();
  const double radius = world.mover_radius();
  auto finish = [&] {
    result.planning_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };

  try {
    std::vector<BlockedDirection> skipped;
    const std::vector<Eigen::Vector3d> directions = CandidateDirections(world, resolved, &skipped);

    // Trace in parallel; the lowest-index free direction wins, so the answer does not depend on
    // scheduling: a direction is abandoned only once an earlier one is known to be free.
    std::vector<LineCheck> checks(directions.size());
    std::atomic<size_t> best{SIZE_MAX};
    runner.ParallelFor(directions.size(), [&](size_t i) {
      auto abort = [&] {
        return best.load() < i || cancel.cancelled();
      };
      if (abort()) {
        checks[i].blocked.travel = -1.0;
        return;
      }
      checks[i] = CheckStraightLine(world, directions[i], resolved, abort);
      if (checks[i].free) {
        size_t current = best.load();
        while (i < current && !best.compare_exchange_weak(current, i)) {
        }
      }
    });
    if (cancel.cancelled()) return Fail(ErrorCode::kCancelled, "removal planning cancelled");

    const size_t winner = best.load();
    const size_t traced = std::min(winner, directions.size());
    for (size_t i = 0; i < traced; ++i) {
      result.blocked_directions.push_back(checks[i].blocked);
      Union(checks[i].blocked.blocked_by, &result.blocked_by);
      result.blocked_by_ground = result.blocked_by_ground || checks[i].blocked.ground;
    }
    result.directions_tried = static_cast<int>(traced + (winner < directions.size() ? 1 : 0));
    if (winner < directions.size()) {
      const Eigen::Vector3d d = directions[winner].normalized();
      const Pose X0 = world.X_WB_start();
      result.found = true;
      result.method = RemovalMethod::kStraight;
      result.direction = d;
      TimePath({X0, Pose{X0.p + checks[winner].length * d, X0.q}}, radius, resolved.nominal_speed,
               &result);
      result.blocked_by.clear();
      result.blocked_by_ground = false;
      finish();
      return result;
    }
    for (BlockedDirection& s : skipped) {
      Union(s.blocked_by, &result.blocked_by);
      result.blocked_by_ground = result.blocked_by_ground || s.ground;
      result.blocked_directions.push_back(std::move(s));
    }
    std::sort(result.blocked_by.begin(), result.blocked_by.end());

    if (!resolved.rrt) {
      result.reason = "every straight line is blocked (" + std::to_string(traced) +
                      " directions traced, " + std::to_string(skipped.size()) +
                      " point into a contact); the RRT is disabled";
      finish();
      return result;
    }
    auto rrt = PlanEscapeRrt(world, resolved, directions, cancel);
    if (!rrt) return tl::unexpected(rrt.error());
    result.rrt_samples = rrt->samples;
    result.rrt_attempts = rrt->attempts;
    if (rrt->found) {
      result.found = true;
      result.method = RemovalMethod::kRrt;
      TimePath(rrt->path, radius, resolved.nominal_speed, &result);
      finish();
      return result;
    }
    result.reason = "every straight line is blocked (" + std::to_string(traced) +
                    " directions traced, " + std::to_string(skipped.size()) +
                    " point into a contact); " + rrt->reason;
  } catch (const std::exception& e) {
    return Fail(ErrorCode::kInternal, std::string("removal planning failed: ") + e.what());
  }
  finish();
  return result;
}

Result<MotionPlan> PlanRemovalSequence(const Scene& scene,
                                       std::shared_ptr<const MotionGeometry> geometry,
                                       const std::vector<int>& body_ids,
                                       const RemovalOptions& options, TaskRunner& runner,
                                       const CancelToken& cancel) {
  if (auto ok = options.Validate("/options"); !ok) return tl::unexpected(ok.error());
  const auto t0 = std::chrono::steady_clock::now();
  if (!geometry) {
    auto built = BuildMotionGeometry(scene);
    if (!built) return tl::unexpected(built.error());
    geometry = *built;
  }
  if (body_ids.empty()) return FailField("/sequence", "names no body");
  uint64_t seen = 0;
  std::vector<int> indices;
  for (size_t i = 0; i < body_ids.size(); ++i) {
    const std::string pointer = "/sequence/" + std::to_string(i);
    const int index = scene.IndexOf(body_ids[i]);
    if (index < 0) return FailField(pointer, "no body with id " + std::to_string(body_ids[i]));
    if (scene.bodies[index].fixed) {
      return FailField(pointer, "body " + std::to_string(body_ids[i]) + " is fixed");
    }
    if ((seen >> index) & 1u) {
      return FailField(pointer, "body " + std::to_string(body_ids[i]) + " is listed twice");
    }
    seen |= uint64_t{1} << index;
    indices.push_back(index);
  }
  const size_t n = scene.bodies.size();
  uint64_t remaining = n >= 64 ? ~uint64_t{0} : (uint64_t{1} << n) - 1;
  MotionPlan plan;
  plan.complete = true;
  for (int index : indices) {
    if (cancel.cancelled()) return Fail(ErrorCode::kCancelled, "removal planning cancelled");
    const uint64_t bit = uint64_t{1} << index;
    auto world = CollisionWorld::Create(scene, geometry, index, remaining & ~bit);
    if (!world) return tl::unexpected(world.error());
    auto step = PlanRemoval(*world, options, runner, cancel);
    if (!step) return tl::unexpected(step.error());
    plan.steps.push_back(std::move(*step));
    if (!plan.steps.back().found) {
      plan.complete = false;
      break;
    }
    remaining &= ~bit;
  }
  plan.planning_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return plan;
}

}  // namespace dismantle
