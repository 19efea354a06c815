#include "core/planning/goals.h"

#include <algorithm>
#include <bit>
#include <chrono>
#include <string>
#include <tuple>
#include <unordered_map>
#include <unordered_set>
#include <utility>

namespace dismantle {
namespace {

uint64_t Bit(int body) {
  return uint64_t{1} << body;
}

// Configurations and their verdicts, evaluated with the plan's budgets: each mask is checked at
// most once, the unknown ones of a batch in parallel.
class Evaluator {
 public:
  Evaluator(const GoalInput& input, uint64_t root, TaskRunner& runner, const ProgressFn& progress,
            const CancelToken& cancel)
      : input_(input),
        root_(root),
        runner_(runner),
        progress_(progress),
        cancel_(cancel),
        start_(std::chrono::steady_clock::now()),
        token_(
            cancel.WithDeadline(start_ + std::chrono::duration_cast<std::chrono::nanoseconds>(
                                             std::chrono::duration<double>(input.time_limit_s)))) {}

  /// Checks the masks not yet known. False when a budget or the cancel ended the search (the
  /// counters say why); errors of the check other than a cancel are returned.
  Result<bool> Evaluate(const std::vector<uint64_t>& masks, int level) {
    if (counters_.truncated) return false;
    std::vector<uint64_t> unknown;
    std::unordered_set<uint64_t> batch;
    for (uint64_t m : masks) {
      if (!known_.count(m) && batch.insert(m).second) unknown.push_back(m);
    }
    if (unknown.empty()) return true;
    if (counters_.evaluated + static_cast<int64_t>(unknown.size()) > input_.max_configurations) {
      return Truncate("configuration budget reached (max_configurations)");
    }
    if (token_.cancelled()) return Stopped();
    std::vector<Result<Verdict>> results(unknown.size(), Verdict::kUnstable);
    runner_.ParallelFor(unknown.size(), [&](size_t i) {
      results[i] = input_.stability(unknown[i], token_);
    });
    for (size_t i = 0; i < unknown.size(); ++i) {
      if (!results[i]) {
        if (results[i].error().code == ErrorCode::kCancelled) return Stopped();
        return tl::unexpected(results[i].error());
      }
    }
    for (size_t i = 0; i < unknown.size(); ++i) {
      const Verdict v = *results[i];
      known_[unknown[i]] = v;
      ++counters_.attempts;
      ++counters_.evaluated;
      if (v == Verdict::kStable) {
        ++counters_.fully_simulated;
        ++counters_.stable_configurations;
      } else if (v == Verdict::kUndecided) {
        ++counters_.undecided;
        if (counters_.undecided_configurations.size() < PlanCounters::kMaxListedUndecided) {
          counters_.undecided_configurations.push_back(unknown[i]);
        }
      }
    }
    if (progress_) {
      PlanProgress p;
      p.level = level;
      p.levels = std::popcount(root_);
      p.evaluated = counters_.evaluated;
      p.stable = counters_.stable_configurations;
      p.attempts = counters_.attempts;
      p.elapsed_s = Elapsed();
      progress_(p);
    }
    return true;
  }

  /// Whether `body` can move out of `mask` (true without a RemovalFn). A cancel or the time
  /// limit truncates the search: false, and the counters say why.
  Result<bool> Removable(uint64_t mask, int body) {
    if (!input_.removal) return true;
    if (counters_.truncated) return false;
    if (token_.cancelled()) return Stopped();
    auto can = input_.removal(mask, body, token_);
    if (!can && can.error().code == ErrorCode::kCancelled) return Stopped();
    if (can && !*can) ++motions_blocked_;
    return can;
  }
  int64_t motions_blocked() const { return motions_blocked_; }

  Verdict verdict(uint64_t mask) const {
    auto it = known_.find(mask);
    return it == known_.end() ? Verdict::kUnstable : it->second;
  }
  bool stable(uint64_t mask) const { return verdict(mask) == Verdict::kStable; }
  bool truncated() const { return counters_.truncated; }

  PlanCounters Finish() {
    counters_.wall_seconds = Elapsed();
    return counters_;
  }

 private:
  bool Truncate(std::string reason) {
    counters_.truncated = true;
    counters_.truncated_reason = std::move(reason);
    return false;
  }
  bool Stopped() {
    return Truncate(cancel_.cancelled() && !cancel_.expired()
                        ? "cancelled"
                        : "time limit reached (time_limit_s)");
  }
  double Elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

  const GoalInput& input_;
  uint64_t root_;
  TaskRunner& runner_;
  const ProgressFn& progress_;
  CancelToken cancel_;
  std::chrono::steady_clock::time_point start_;
  CancelToken token_;
  std::unordered_map<uint64_t, Verdict> known_;
  PlanCounters counters_;
  int64_t motions_blocked_ = 0;  // removals with a stable rest and no motion
};

// Why a search found nothing, in words, for the answer.
std::string NotFoundReason(const PlanCounters& counters, bool root_stable, int64_t blocked,
                           const char* what) {
  if (counters.truncated) return "the search was cut short: " + counters.truncated_reason;
  if (!root_stable) return "the configuration to start from is not stable";
  std::string reason = std::string("no ") + what + " exists through stable configurations";
  if (blocked > 0) {
    reason += " with a motion for every removal (" + std::to_string(blocked) +
              (blocked == 1 ? " removal" : " removals") + " with a stable rest had no motion)";
  }
  return reason;
}

Result<uint64_t> MovableMask(const GoalInput& input, uint64_t mask, const char* what) {
  const uint64_t movable = input.scene->MovableMask();
  if (mask == 0) return movable;
  if ((mask & ~movable) != 0) {
    return Fail(ErrorCode::kInvalidArgument,
                std::string(what) + " names bodies that are fixed or not in the scene");
  }
  return mask;
}

// The depth-first search of FindSequence: `path` holds the removals from the root to `mask`.
class SequenceSearch {
 public:
  SequenceSearch(const GoalInput& input, Evaluator& evaluator, int batch)
      : input_(input), evaluator_(evaluator), batch_(std::max(1, batch)) {}

  /// True when a sequence from `mask` (stable) was found; `path` then holds it but for the last
  /// body.
  Result<bool> From(uint64_t mask, std::vector<int>* path, std::vector<uint64_t>* configurations,
                    int level) {
    if (mask == 0) return true;
    if (std::popcount(mask) == 1) return evaluator_.Removable(mask, std::countr_zero(mask));
    if (dead_.count(mask)) return false;
    const std::vector<int> order =
        RemovalOrder(*input_.scene, *input_.geometry, *input_.contact_graph, mask);
    for (size_t first = 0; first < order.size(); first += batch_) {
      const size_t last = std::min(order.size(), first + batch_);
      std::vector<uint64_t> children;
      for (size_t k = first; k < last; ++k)
        children.push_back(mask & ~Bit(order[k]));
      auto ok = evaluator_.Evaluate(children, level + 1);
      if (!ok) return tl::unexpected(ok.error());
      if (!*ok) return false;
      for (size_t k = first; k < last; ++k) {
        const uint64_t child = mask & ~Bit(order[k]);
        if (!evaluator_.stable(child)) continue;
        auto moves = evaluator_.Removable(mask, order[k]);
        if (!moves) return tl::unexpected(moves.error());
        if (!*moves) {
          if (evaluator_.truncated()) return false;
          continue;
        }
        path->push_back(order[k]);
        configurations->push_back(child);
        auto found = From(child, path, configurations, level + 1);
        if (!found) return found;
        if (*found) return true;
        path->pop_back();
        configurations->pop_back();
      }
    }
    dead_.insert(mask);
    return false;
  }

 private:
  const GoalInput& input_;
  Evaluator& evaluator_;
  size_t batch_;
  std::unordered_set<uint64_t> dead_;  // stable configurations with no sequence
};

}  // namespace

std::vector<int> RemovalOrder(const Scene& scene, const SceneGeometry& geometry,
                              const ContactGraph& contacts, uint64_t mask) {
  std::vector<double> height(scene.bodies.size(), 0.0);
  for (size_t i = 0; i < scene.bodies.size(); ++i) {
    height[i] = (scene.bodies[i].X_WB * scene.bodies[i].mass_properties.p_BoBcm).z();
  }
  // A touching body counts as resting on another when its mass centre is higher by more than
  // this fraction of the lower body's size.
  constexpr double kAbove = 0.1;
  std::vector<std::tuple<int, double, int, int>> keys;
  for (int i = 0; i < 64; ++i) {
    if (!(mask & Bit(i))) continue;
    const uint64_t touching = contacts.adjacency[i];
    int loads = 0;
    for (int j = 0; j < 64; ++j) {
      if (j == i || !(mask & touching & Bit(j))) continue;
      if (height[j] > height[i] + kAbove * geometry.bodies[i].size) ++loads;
    }
    const int contact_count =
        std::popcount(touching & (mask | contacts.fixed)) + ((contacts.on_ground & Bit(i)) ? 1 : 0);
    keys.emplace_back(loads, -height[i], contact_count, i);
  }
  std::sort(keys.begin(), keys.end());
  std::vector<int> order;
  for (const auto& k : keys)
    order.push_back(std::get<3>(k));
  return order;
}

Result<RemovableResult> FindRemovable(const GoalInput& input, uint64_t from, TaskRunner& runner,
                                      const ProgressFn& progress, const CancelToken& cancel) {
  auto mask = MovableMask(input, from, "the configuration");
  if (!mask) return tl::unexpected(mask.error());
  RemovableResult result;
  result.from = *mask;
  Evaluator evaluator(input, *mask, runner, progress, cancel);
  std::vector<uint64_t> masks{*mask};
  for (int b = 0; b < 64; ++b) {
    if (*mask & Bit(b)) masks.push_back(*mask & ~Bit(b));
  }
  auto ok = evaluator.Evaluate(masks, 1);
  if (!ok) return tl::unexpected(ok.error());
  if (*ok) {
    result.from_verdict = evaluator.verdict(*mask);
    for (int b = 0; b < 64; ++b) {
      if (!(*mask & Bit(b))) continue;
      const Verdict rest = evaluator.verdict(*mask & ~Bit(b));
      result.verdicts.push_back({b, rest});
      if (rest == Verdict::kStable) result.removable.push_back(b);
    }
  }
  result.counters = evaluator.Finish();
  return result;
}

Result<SequenceResult> FindSequence(const GoalInput& input, TaskRunner& runner,
                                    const ProgressFn& progress, const CancelToken& cancel) {
  const uint64_t root = input.scene->MovableMask();
  SequenceResult result;
  Evaluator evaluator(input, root, runner, progress, cancel);
  auto ok = evaluator.Evaluate({root}, 0);
  if (!ok) return tl::unexpected(ok.error());
  if (*ok && evaluator.stable(root)) {
    SequenceSearch search(input, evaluator, runner.concurrency());
    std::vector<int> path;
    std::vector<uint64_t> configurations{root};
    auto found = search.From(root, &path, &configurations, 0);
    if (!found) return tl::unexpected(found.error());
    if (*found) {
      const uint64_t last = root & ~[&] {
        uint64_t removed = 0;
        for (int b : path)
          removed |= Bit(b);
        return removed;
      }();
      if (last != 0) path.push_back(std::countr_zero(last));
      result.found = true;
      result.sequence = std::move(path);
      result.configurations = std::move(configurations);
    }
  }
  result.counters = evaluator.Finish();
  result.motions_blocked = evaluator.motions_blocked();
  if (!result.found) {
    result.reason = NotFoundReason(result.counters, evaluator.stable(root), result.motions_blocked,
                                   "complete sequence");
  }
  return result;
}

Result<FreeResult> FindFewestRemovals(const GoalInput& input, int target, TaskRunner& runner,
                                      const ProgressFn& progress, const CancelToken& cancel) {
  const uint64_t root = input.scene->MovableMask();
  if (target < 0 || target >= 64 || !(root & Bit(target))) {
    return Fail(ErrorCode::kInvalidArgument, "the target is not a movable body of the scene");
  }
  FreeResult result;
  result.target = target;
  Evaluator evaluator(input, root, runner, progress, cancel);
  const uint64_t alone = Bit(target);
  // Where each configuration was first reached from: (parent, removed body).
  std::unordered_map<uint64_t, std::pair<uint64_t, int>> parent;
  auto found = [&](uint64_t x) {
    for (uint64_t at = x; at != root;) {
      const auto [up, body] = parent.at(at);
      result.removals.push_back(body);
      at = up;
    }
    std::reverse(result.removals.begin(), result.removals.end());
    result.found = true;
    result.counters = evaluator.Finish();
    result.motions_blocked = evaluator.motions_blocked();
    return result;
  };
  // The target comes out of x: the rest stays (or nothing is left) and it has a motion.
  auto frees = [&](uint64_t x) -> Result<bool> {
    if (!evaluator.stable(x) || (x != alone && !evaluator.stable(x & ~alone))) return false;
    return evaluator.Removable(x, target);
  };
  auto ok = evaluator.Evaluate({root}, 0);
  if (!ok) return tl::unexpected(ok.error());
  std::vector<uint64_t> level;
  if (*ok && evaluator.stable(root)) {
    if (root != alone) ok = evaluator.Evaluate({root & ~alone}, 1);
    if (!ok) return tl::unexpected(ok.error());
    if (*ok) {
      auto free = frees(root);
      if (!free) return tl::unexpected(free.error());
      if (*free) return found(root);
      if (!evaluator.truncated()) level.push_back(root);
    }
  }
  // Depth by depth, so the first configuration that frees the target has the fewest removals;
  // within a depth the candidates are checked in batches, bodies resting on the target (or on
  // what rests on it) first, and the search stops at the first that frees it.
  const size_t batch = static_cast<size_t>(std::max(1, runner.concurrency()));
  for (int depth = 1; !level.empty(); ++depth) {
    std::vector<uint64_t> candidates;
    for (uint64_t x : level) {
      for (int b : FreeOrder(*input.scene, *input.geometry, *input.contact_graph, x, target)) {
        const uint64_t child = x & ~Bit(b);
        if (parent.emplace(child, std::make_pair(x, b)).second) candidates.push_back(child);
      }
    }
    std::vector<uint64_t> next;
    for (size_t first = 0; first < candidates.size(); first += batch) {
      const std::vector<uint64_t> children(
          candidates.begin() + first,
          candidates.begin() + std::min(candidates.size(), first + batch));
      ok = evaluator.Evaluate(children, depth);
      if (!ok) return tl::unexpected(ok.error());
      if (!*ok) break;
      std::vector<uint64_t> rests;
      const size_t fresh = next.size();
      for (uint64_t c : children) {
        if (!evaluator.stable(c)) continue;
        // The removal that reached c needs a motion too.
        const auto [up, body] = parent.at(c);
        auto moves = evaluator.Removable(up, body);
        if (!moves) return tl::unexpected(moves.error());
        if (!*moves) {
          if (evaluator.truncated()) break;
          continue;
        }
        next.push_back(c);
        if (c != alone) rests.push_back(c & ~alone);
      }
      if (evaluator.truncated()) {
        ok = false;
        break;
      }
      ok = evaluator.Evaluate(rests, depth + 1);
      if (!ok) return tl::unexpected(ok.error());
      if (!*ok) break;
      for (size_t k = fresh; k < next.size(); ++k) {
        const uint64_t c = next[k];
        auto free = frees(c);
        if (!free) return tl::unexpected(free.error());
        if (*free) return found(c);
        if (evaluator.truncated()) break;
      }
      if (evaluator.truncated()) {
        ok = false;
        break;
      }
    }
    if (!*ok) break;
    level = std::move(next);
  }
  result.counters = evaluator.Finish();
  result.motions_blocked = evaluator.motions_blocked();
  result.reason = NotFoundReason(result.counters, evaluator.stable(root), result.motions_blocked,
                                 "order of removals that frees it");
  return result;
}

std::vector<int> FreeOrder(const Scene& scene, const SceneGeometry& geometry,
                           const ContactGraph& contacts, uint64_t mask, int target) {
  // The bodies above the target through contacts: what rests on it, what rests on those, ...
  std::vector<double> height(scene.bodies.size(), 0.0);
  for (size_t i = 0; i < scene.bodies.size(); ++i)
    height[i] = (scene.bodies[i].X_WB * scene.bodies[i].mass_properties.p_BoBcm).z();
  uint64_t above = 0;
  std::vector<int> stack{target};
  while (!stack.empty()) {
    const int b = stack.back();
    stack.pop_back();
    for (int j = 0; j < 64; ++j) {
      if (!(mask & contacts.adjacency[b] & Bit(j)) || (above & Bit(j)) || j == target) continue;
      if (height[j] <= height[b]) continue;
      above |= Bit(j);
      stack.push_back(j);
    }
  }
  std::vector<int> order;
  const std::vector<int> general = RemovalOrder(scene, geometry, contacts, mask);
  for (int b : general) {
    if (above & Bit(b)) order.push_back(b);
  }
  for (int b : general) {
    if (!(above & Bit(b)) && b != target) order.push_back(b);
  }
  return order;
}

}  // namespace dismantle
