#include "core/graph/layered_layout.h"

#include <algorithm>
#include <utility>

namespace dismantle {
namespace {

// Adjacency in compressed rows: the neighbours of node i are ids[begin[i] .. begin[i + 1]).
struct Adjacency {
  std::vector<uint32_t> begin;
  std::vector<uint32_t> ids;
};

// Reorders one layer by the barycenters of its neighbours' orders (stable, so ties keep the
// current order); a node without neighbours keeps its own order as its key.
void SortLayer(std::vector<uint32_t>& layer, const Adjacency& neighbours, std::vector<int>& order,
               std::vector<std::pair<double, uint32_t>>& keyed) {
  keyed.clear();
  for (uint32_t id : layer) {
    const uint32_t first = neighbours.begin[id];
    const uint32_t last = neighbours.begin[id + 1];
    double key = order[id];
    if (last > first) {
      double sum = 0.0;
      for (uint32_t k = first; k < last; ++k)
        sum += order[neighbours.ids[k]];
      key = sum / (last - first);
    }
    keyed.emplace_back(key, id);
  }
  std::stable_sort(keyed.begin(), keyed.end(), [](const auto& a, const auto& b) {
    return a.first < b.first;
  });
  for (size_t i = 0; i < keyed.size(); ++i) {
    layer[i] = keyed[i].second;
    order[keyed[i].second] = static_cast<int>(i);
  }
}

}  // namespace

std::unordered_map<uint64_t, NodePosition> LayeredLayout(const DisassemblyGraph& graph,
                                                         const LayoutOptions& options) {
  std::unordered_map<uint64_t, NodePosition> out;
  const size_t n = graph.size();
  if (n == 0) return out;
  const uint64_t root = graph.root();

  // Local ids sorted by (layer, mask): the initial order, and a layer's masks are sorted for
  // binary search, so no hash lookups are needed for the arcs.
  std::vector<std::pair<int, uint64_t>> sorted;
  sorted.reserve(n);
  for (const GraphNode& node : graph.nodes())
    sorted.emplace_back(graph.Level(node.mask), node.mask);
  std::sort(sorted.begin(), sorted.end());
  const int layer_count = sorted.back().first + 1;
  std::vector<uint64_t> masks(n);
  std::vector<int> layer_of(n);
  std::vector<uint32_t> layer_begin(layer_count + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    layer_of[i] = sorted[i].first;
    masks[i] = sorted[i].second;
    ++layer_begin[layer_of[i] + 1];
  }
  for (int k = 0; k < layer_count; ++k)
    layer_begin[k + 1] += layer_begin[k];

  // Children: remove one root body, look the mask up in the next layer.
  Adjacency children;
  children.begin.assign(n + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    const int next = layer_of[i] + 1;
    if (next < layer_count) {
      const auto first = masks.begin() + layer_begin[next];
      const auto last = masks.begin() + layer_begin[next + 1];
      for (uint64_t rest = masks[i] & root; rest != 0; rest &= rest - 1) {
        const uint64_t child = masks[i] & ~(rest & (~rest + 1));
        const auto it = std::lower_bound(first, last, child);
        if (it != last && *it == child) {
          children.ids.push_back(static_cast<uint32_t>(it - masks.begin()));
        }
      }
    }
    children.begin[i + 1] = static_cast<uint32_t>(children.ids.size());
  }

  // Parents: the same arcs reversed.
  Adjacency parents;
  parents.begin.assign(n + 1, 0);
  parents.ids.resize(children.ids.size());
  for (uint32_t c : children.ids)
    ++parents.begin[c + 1];
  for (size_t i = 0; i < n; ++i)
    parents.begin[i + 1] += parents.begin[i];
  std::vector<uint32_t> fill(parents.begin.begin(), parents.begin.end() - 1);
  for (size_t i = 0; i < n; ++i) {
    for (uint32_t k = children.begin[i]; k < children.begin[i + 1]; ++k) {
      parents.ids[fill[children.ids[k]]++] = static_cast<uint32_t>(i);
    }
  }

  std::vector<std::vector<uint32_t>> layers(layer_count);
  std::vector<int> order(n);
  for (int k = 0; k < layer_count; ++k) {
    for (uint32_t id = layer_begin[k]; id < layer_begin[k + 1]; ++id) {
      order[id] = static_cast<int>(id - layer_begin[k]);
      layers[k].push_back(id);
    }
  }

  std::vector<std::pair<double, uint32_t>> keyed;
  for (int sweep = 0; sweep < options.sweeps; ++sweep) {
    for (int k = 1; k < layer_count; ++k)
      SortLayer(layers[k], parents, order, keyed);
    for (int k = layer_count - 2; k >= 0; --k)
      SortLayer(layers[k], children, order, keyed);
  }

  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    const int layer = layer_of[i];
    const double half_width = (static_cast<double>(layers[layer].size()) - 1.0) / 2.0;
    out.emplace(masks[i],
                NodePosition{layer, order[i], order[i] - half_width, static_cast<double>(layer)});
  }
  return out;
}

}  // namespace dismantle
