// Times the layered layout and the sequence count on complete graphs (every non-empty subset of
// n isolated bodies stable: 2^n - 1 nodes, n! sequences), the largest graphs the planner meets.
//   graph_bench
#include <chrono>
#include <cstdint>
#include <cstdio>

#include "core/graph/graph_queries.h"
#include "core/graph/layered_layout.h"

namespace {

double MillisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace

int main() {
  std::printf("| bodies | nodes | build ms | layout ms | counting ms | sequences |\n");
  std::printf("|---:|---:|---:|---:|---:|---:|\n");
  for (int n : {12, 14, 16}) {
    const uint64_t root = (uint64_t{1} << n) - 1;
    auto start = std::chrono::steady_clock::now();
    dismantle::DisassemblyGraph graph(root);
    for (uint64_t mask = root; mask != 0; --mask) {
      graph.Add(mask, dismantle::Decision::kSimulated);
    }
    const double build_ms = MillisecondsSince(start);

    start = std::chrono::steady_clock::now();
    const auto positions = dismantle::LayeredLayout(graph);
    const double layout_ms = MillisecondsSince(start);

    start = std::chrono::steady_clock::now();
    const dismantle::SequenceCounter counter(graph);
    const std::string sequences = counter.Count(root).ToString();
    const double counting_ms = MillisecondsSince(start);

    if (positions.size() != graph.size()) {
      std::fprintf(stderr, "layout lost nodes: %zu of %zu\n", positions.size(), graph.size());
      return 1;
    }
    std::printf("| %d | %zu | %.1f | %.1f | %.1f | %s |\n", n, graph.size(), build_ms, layout_ms,
                counting_ms, sequences.c_str());
  }
  return 0;
}
