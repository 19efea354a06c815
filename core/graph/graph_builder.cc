#include "core/graph/graph_builder.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <map>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include "core/graph/graph_queries.h"

namespace dismantle {
namespace {

uint64_t Bit(int i) {
  return uint64_t{1} << i;
}

std::string TimeLimitReason(double seconds) {
  char text[64];
  std::snprintf(text, sizeof(text), "time limit of %g s reached", seconds);
  return text;
}

// What is known about one configuration of the current level while it is being decided.
struct Candidate {
  uint64_t mask = 0;
  bool precedence_ok = false;      // B holds from at least one stable parent
  std::vector<uint64_t> clusters;  // with C, when there is more than one
  bool decided = false;
  Verdict verdict = Verdict::kUnstable;
  Decision decision = Decision::kSimulated;
};

}  // namespace

std::string Optimizations::ToString() const {
  std::string out;
  auto add = [&out](bool on, const char* letter) {
    if (!on) return;
    if (!out.empty()) out += "+";
    out += letter;
  };
  add(a, "A");
  add(b, "B");
  add(c, "C");
  add(d, "D");
  return out.empty() ? "none" : out;
}

Result<Optimizations> ParseOptimizations(const std::string& text, const std::string& pointer) {
  Optimizations o;
  std::string lower;
  for (char ch : text)
    lower.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(ch))));
  if (lower == "none" || lower.empty()) return o;
  for (char ch : lower) {
    switch (ch) {
      case 'a': o.a = true; break;
      case 'b': o.b = true; break;
      case 'c': o.c = true; break;
      case 'd': o.d = true; break;
      case '+':
      case ',':
      case ' ': break;
      default:
        return FailField(pointer, "unknown optimization '" + std::string(1, ch) +
                                      "' (use none or letters A, B, C, D)");
    }
  }
  return o;
}

Result<PlanResult> BuildDisassemblyGraph(const PlanInput& input, const StabilityFn& stability,
                                         const PlanOptions& options, TaskRunner& runner,
                                         const ProgressFn& progress, const CancelToken& cancel) {
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  const Optimizations opt = options.optimizations;
  const bool clustering = opt.c || opt.d;
  if (input.root == 0) return FailField("/root", "the scene has no movable body");
  if (clustering && input.contact_graph == nullptr) {
    return Fail(ErrorCode::kInvalidArgument, "optimization C needs the contact graph");
  }
  if (options.max_configurations < 1) {
    return FailField("/max_configurations", "must be at least 1");
  }
  if (!(options.time_limit_s > 0)) return FailField("/time_limit_s", "must be positive");

  // A: every prefix of every demonstration. B: R = pairs (a before b) common to every complete
  // demonstration; after[r] = the bodies r must precede.
  std::unordered_set<uint64_t> prefixes;
  std::vector<uint64_t> after(64, 0);
  bool have_complete = false;
  for (size_t d = 0; d < input.demonstrations.size(); ++d) {
    uint64_t prefix = 0;
    std::vector<uint64_t> demo_after(64, 0);
    for (size_t k = 0; k < input.demonstrations[d].size(); ++k) {
      const int body = input.demonstrations[d][k];
      if (body < 0 || body >= 64 || !(input.root & Bit(body)) || (prefix & Bit(body))) {
        return FailField("/demonstrations/" + std::to_string(d) + "/" + std::to_string(k),
                         "names a body that is not movable, or repeats one");
      }
      for (uint64_t rest = prefix; rest != 0; rest &= rest - 1) {
        demo_after[std::countr_zero(rest)] |= Bit(body);
      }
      prefix |= Bit(body);
      prefixes.insert(prefix);
    }
    if (prefix == input.root) {
      if (!have_complete) {
        after = demo_after;
        have_complete = true;
      } else {
        for (int i = 0; i < 64; ++i)
          after[i] &= demo_after[i];
      }
    }
  }
  const bool precedence = opt.b && have_complete;

  const CancelToken token =
      cancel.WithDeadline(std::chrono::steady_clock::now() +
                          std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                              std::chrono::duration<double>(options.time_limit_s)));

  PlanResult result;
  result.graph = DisassemblyGraph(input.root);
  PlanCounters& counters = result.counters;
  if (input.contact_graph != nullptr)
    result.root_clusters = Clusters(*input.contact_graph, input.root);

  // Stability of every configuration simulated so far (clusters included), and of clusters
  // decided by A, so that nothing is simulated twice.
  std::unordered_map<uint64_t, Verdict> known;
  const int levels = std::popcount(input.root);
  std::vector<uint64_t> frontier;
  Error failure;
  bool failed = false;

  auto stop = [&counters](std::string why) {
    counters.truncated = true;
    counters.truncated_reason = std::move(why);
  };

  for (int level = 0; level < levels && !counters.truncated; ++level) {
    // Rules alone can decide whole levels without a check polling the token.
    if (token.cancelled()) {
      stop(cancel.cancelled() && !token.expired() ? "cancelled"
                                                  : TimeLimitReason(options.time_limit_s));
      break;
    }
    // The candidates of this level: the root, or every child of a stable node.
    std::map<uint64_t, Candidate> candidates;
    if (level == 0) {
      candidates[input.root].mask = input.root;
    } else {
      for (uint64_t parent : frontier) {
        if (DisassemblyGraph::IsTerminal(parent)) continue;
        for (uint64_t rest = parent; rest != 0; rest &= rest - 1) {
          const int r = std::countr_zero(rest);
          Candidate& c = candidates[parent & ~Bit(r)];
          c.mask = parent & ~Bit(r);
          if (precedence && (after[r] & parent) == 0) c.precedence_ok = true;
        }
        if (counters.evaluated + static_cast<int64_t>(candidates.size()) >
            options.max_configurations) {
          break;
        }
      }
    }
    if (counters.evaluated + static_cast<int64_t>(candidates.size()) > options.max_configurations) {
      stop("configuration budget of " + std::to_string(options.max_configurations) + " reached");
      break;
    }

    // Decide what the rules can, and collect the simulations this level needs.
    std::set<uint64_t> to_simulate;
    for (auto& [mask, c] : candidates) {
      if (opt.a && prefixes.count(mask)) {
        c.decided = true;
        c.verdict = Verdict::kStable;
        c.decision = Decision::kPriorA;
      } else if (c.precedence_ok) {
        c.decided = true;
        c.verdict = Verdict::kStable;
        c.decision = Decision::kPrecedenceB;
      } else if (clustering) {
        std::vector<uint64_t> clusters = Clusters(*input.contact_graph, mask);
        if (clusters.size() > 1) {
          for (uint64_t cluster : clusters) {
            if (known.count(cluster)) continue;
            if (opt.a && prefixes.count(cluster)) {
              known[cluster] = Verdict::kStable;
              continue;
            }
            to_simulate.insert(cluster);
          }
          c.clusters = std::move(clusters);
        } else if (auto it = known.find(mask); it != known.end()) {
          // Met before as a cluster of a larger configuration.
          c.decided = true;
          c.verdict = it->second;
          c.decision = Decision::kClustersC;
        } else {
          to_simulate.insert(mask);
        }
      } else {
        to_simulate.insert(mask);
      }
    }

    // Simulate (in parallel with D), in a fixed order so results do not depend on scheduling.
    const std::vector<uint64_t> batch(to_simulate.begin(), to_simulate.end());
    std::vector<Result<Verdict>> outcomes(batch.size(), Verdict::kUndecided);
    if (!batch.empty()) {
      auto run = [&](size_t i) {
        if (token.cancelled()) {
          outcomes[i] = Fail(ErrorCode::kCancelled, "plan cancelled");
          return;
        }
        outcomes[i] = stability(batch[i], token);
      };
      if (opt.d) {
        // Start the slowest checks first (a check costs roughly in proportion to its bodies), so
        // that no worker is left with a large one at the end of the level. Only the start order
        // changes: each outcome keeps its slot, so the results do not depend on it.
        std::vector<size_t> order(batch.size());
        for (size_t i = 0; i < order.size(); ++i)
          order[i] = i;
        std::stable_sort(order.begin(), order.end(), [&batch](size_t x, size_t y) {
          return std::popcount(batch[x]) > std::popcount(batch[y]);
        });
        runner.ParallelFor(order.size(), [&](size_t k) {
          run(order[k]);
        });
      } else if (runner.spreads_checks()) {
        // Without D the level's checks still go out at once to a runner that spreads them
        // over other processes (a plan asks one at a time otherwise).
        runner.ParallelFor(batch.size(), run);
      } else {
        for (size_t i = 0; i < batch.size(); ++i)
          run(i);
      }
    }
    bool interrupted = false;
    for (size_t i = 0; i < batch.size(); ++i) {
      if (!outcomes[i]) {
        if (outcomes[i].error().code == ErrorCode::kCancelled) {
          interrupted = true;
          continue;
        }
        if (!failed) {
          failure = outcomes[i].error();
          failed = true;
        }
        continue;
      }
      ++counters.attempts;
      if (*outcomes[i] == Verdict::kStable) ++counters.fully_simulated;
      known[batch[i]] = *outcomes[i];
    }
    if (failed) return tl::unexpected(failure);
    if (interrupted) {
      stop(cancel.cancelled() && !token.expired() ? "cancelled"
                                                  : TimeLimitReason(options.time_limit_s));
      break;
    }

    // Resolve the rest and keep the stable ones.
    std::vector<uint64_t> next;
    for (auto& [mask, c] : candidates) {
      if (!c.decided) {
        if (!c.clusters.empty()) {
          // Unstable if any cluster falls; otherwise undecided if any cluster is.
          c.verdict = Verdict::kStable;
          for (uint64_t k : c.clusters) {
            const Verdict v = known.at(k);
            if (v == Verdict::kUnstable) {
              c.verdict = v;
              break;
            }
            if (v == Verdict::kUndecided) c.verdict = v;
          }
          c.decision = Decision::kClustersC;
        } else {
          c.verdict = known.at(mask);
          c.decision = Decision::kSimulated;
        }
        c.decided = true;
      }
      ++counters.evaluated;
      if (c.verdict == Verdict::kUndecided) {
        ++counters.undecided;
        if (counters.undecided_configurations.size() < PlanCounters::kMaxListedUndecided)
          counters.undecided_configurations.push_back(mask);
      }
      switch (c.decision) {
        case Decision::kPriorA: ++counters.decided_by_a; break;
        case Decision::kPrecedenceB: ++counters.decided_by_b; break;
        case Decision::kClustersC: ++counters.decided_by_c; break;
        case Decision::kSimulated: break;
      }
      if (c.verdict == Verdict::kStable) {
        result.graph.Add(mask, c.decision);
        next.push_back(mask);
      }
    }
    frontier = std::move(next);
    if (progress) {
      PlanProgress p;
      p.level = level;
      p.levels = levels;
      p.evaluated = counters.evaluated;
      p.stable = static_cast<int64_t>(result.graph.size());
      p.attempts = counters.attempts;
      p.elapsed_s = elapsed();
      progress(p);
    }
    if (frontier.empty()) break;
  }

  counters.stable_configurations = static_cast<int64_t>(result.graph.size());
  const SequenceCounter counter(result.graph);
  counters.sequences = counter.Count(input.root).ToString();
  counters.wall_seconds = elapsed();
  return result;
}

}  // namespace dismantle
