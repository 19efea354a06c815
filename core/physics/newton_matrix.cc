#include "core/physics/newton_matrix.h"

#include <algorithm>
#include <numeric>

namespace dismantle {

NewtonLayout NewtonLayout::Dense(int n) {
  NewtonLayout layout;
  layout.n = n;
  layout.upper = layout.lower = std::max(0, n - 1);
  layout.to_solver.resize(n);
  std::iota(layout.to_solver.begin(), layout.to_solver.end(), 0);
  layout.to_state = layout.to_solver;
  return layout;
}

std::vector<int> ReverseCuthillMcKee(const std::vector<std::vector<bool>>& adjacency) {
  const int n = static_cast<int>(adjacency.size());
  std::vector<int> degree(n, 0);
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b)
      degree[a] += (a != b && adjacency[a][b]) ? 1 : 0;
  }
  std::vector<bool> placed(n, false);
  std::vector<int> order;
  order.reserve(n);
  while (static_cast<int>(order.size()) < n) {
    int start = -1;
    for (int a = 0; a < n; ++a) {
      if (!placed[a] && (start < 0 || degree[a] < degree[start])) start = a;
    }
    placed[start] = true;
    size_t head = order.size();
    order.push_back(start);
    while (head < order.size()) {
      const int a = order[head++];
      std::vector<int> next;
      for (int b = 0; b < n; ++b) {
        if (!placed[b] && adjacency[a][b]) next.push_back(b);
      }
      std::stable_sort(next.begin(), next.end(), [&degree](int x, int y) {
        return degree[x] < degree[y];
      });
      for (int b : next) {
        placed[b] = true;
        order.push_back(b);
      }
    }
  }
  std::reverse(order.begin(), order.end());
  return order;
}

NewtonLayout NewtonLayout::Band(int n, const std::vector<BodyColumns>& columns,
                                const std::vector<std::vector<bool>>& touching) {
  if (touching.size() != columns.size()) return Dense(n);
  const std::vector<int> order = ReverseCuthillMcKee(touching);
  NewtonLayout layout;
  layout.solver = NewtonSolver::kBand;
  layout.n = n;
  layout.to_solver.assign(n, -1);
  layout.to_state.assign(n, -1);
  std::vector<int> first(columns.size()), size(columns.size());
  int next = 0;
  for (int body : order) {
    const BodyColumns& c = columns[body];
    first[body] = next;
    size[body] = c.nq + c.nu;
    auto place = [&](int state) {
      if (state < 0 || state >= n || layout.to_solver[state] >= 0 || next >= n) {
        next = n + 1;  // marks the layout broken
        return;
      }
      layout.to_solver[state] = next;
      layout.to_state[next] = state;
      ++next;
    };
    for (int k = 0; k < c.nq; ++k)
      place(c.q + k);
    for (int k = 0; k < c.nu; ++k)
      place(c.u + k);
  }
  if (next != n) return Dense(n);
  int width = 0;
  for (size_t a = 0; a < columns.size(); ++a) {
    for (size_t b = 0; b < columns.size(); ++b) {
      if (!touching[a][b]) continue;
      // Rows of body a against columns of body b: their farthest entries.
      width = std::max(width, first[a] + size[a] - 1 - first[b]);
    }
  }
  layout.upper = layout.lower = width;
  return layout;
}

NewtonLayout NewtonLayout::Cheapest(int n, const std::vector<BodyColumns>& columns,
                                    const std::vector<std::vector<bool>>& touching) {
  NewtonLayout band = Band(n, columns, touching);
  if (band.solver != NewtonSolver::kBand) return band;
  // LU work: band about 2 n l (l + u + 1), dense about 2/3 n^3. SUNDIALS keeps l + u extra
  // rows for the fill, which must stay inside the matrix.
  const double l = band.lower, u = band.upper, size = n;
  const bool fits = band.lower + band.upper < n - 1;
  if (fits && 3.0 * 2.0 * size * l * (l + u + 1.0) < 2.0 / 3.0 * size * size * size) return band;
  return Dense(n);
}

void NewtonMatrix::Clear() {
  const int n = layout_.n;
  for (int j = 0; j < n; ++j)
    std::fill(cols_[j], cols_[j] + column_length_, 0.0);
}

}  // namespace dismantle
