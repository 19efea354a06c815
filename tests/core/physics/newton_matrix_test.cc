// The Newton matrix layouts: the body order along the contacts, its band, and the storage.
#include "core/physics/newton_matrix.h"

#include <algorithm>
#include <vector>

#include <gtest/gtest.h>

namespace dismantle {
namespace {

// n bodies of Simbody's layout: all q (7 each), then all u (6 each).
std::vector<BodyColumns> FreeColumns(int bodies) {
  std::vector<BodyColumns> columns;
  for (int b = 0; b < bodies; ++b)
    columns.push_back({7 * b, 7, 7 * bodies + 6 * b, 6});
  return columns;
}

std::vector<std::vector<bool>> Chain(int n, const std::vector<int>& order) {
  std::vector<std::vector<bool>> adjacency(n, std::vector<bool>(n, false));
  for (int k = 0; k < n; ++k)
    adjacency[k][k] = true;
  for (size_t k = 0; k + 1 < order.size(); ++k)
    adjacency[order[k]][order[k + 1]] = adjacency[order[k + 1]][order[k]] = true;
  return adjacency;
}

TEST(NewtonMatrixTest, CuthillMcKeeFollowsAShuffledChain) {
  // A chain 3-0-5-1-4-2: neighbours in the chain end up next to each other in the order.
  const std::vector<int> chain = {3, 0, 5, 1, 4, 2};
  const std::vector<int> order = ReverseCuthillMcKee(Chain(6, chain));
  ASSERT_EQ(order.size(), 6u);
  std::vector<int> position(6);
  for (int k = 0; k < 6; ++k)
    position[order[k]] = k;
  for (size_t k = 0; k + 1 < chain.size(); ++k)
    EXPECT_EQ(std::abs(position[chain[k]] - position[chain[k + 1]]), 1);
}

TEST(NewtonMatrixTest, BandOfAChainIsTwoBodiesWide) {
  const int bodies = 20, n = 13 * bodies;
  const NewtonLayout layout = NewtonLayout::Band(
      n, FreeColumns(bodies),
      Chain(bodies, {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19}));
  ASSERT_EQ(layout.solver, NewtonSolver::kBand);
  // Neighbours' blocks are adjacent: the farthest entry is 2 x 13 - 1 from the diagonal.
  EXPECT_EQ(layout.lower, 25);
  EXPECT_EQ(layout.upper, 25);
  // A permutation, and each body's 13 coordinates together.
  std::vector<int> seen(n, 0);
  for (int k = 0; k < n; ++k) {
    ASSERT_GE(layout.to_solver[k], 0);
    ++seen[layout.to_solver[k]];
    EXPECT_EQ(layout.to_state[layout.to_solver[k]], k);
  }
  EXPECT_TRUE(std::all_of(seen.begin(), seen.end(), [](int c) {
    return c == 1;
  }));
  const std::vector<BodyColumns> columns = FreeColumns(bodies);
  for (const BodyColumns& c : columns) {
    std::vector<int> at;
    for (int k = 0; k < 7; ++k)
      at.push_back(layout.to_solver[c.q + k]);
    for (int k = 0; k < 6; ++k)
      at.push_back(layout.to_solver[c.u + k]);
    EXPECT_EQ(*std::max_element(at.begin(), at.end()) - *std::min_element(at.begin(), at.end()),
              12);
  }
  // Large and narrow: the band is the cheaper; two bodies all touching: dense.
  EXPECT_EQ(
      NewtonLayout::Cheapest(n, columns, Chain(bodies, {0,  1,  2,  3,  4,  5,  6,  7,  8,  9,
                                                        10, 11, 12, 13, 14, 15, 16, 17, 18, 19}))
          .solver,
      NewtonSolver::kBand);
  EXPECT_EQ(NewtonLayout::Cheapest(26, FreeColumns(2), Chain(2, {0, 1})).solver,
            NewtonSolver::kDense);
}

TEST(NewtonMatrixTest, ColumnsThatMissTheStateGiveDense) {
  std::vector<BodyColumns> columns = FreeColumns(3);
  columns[2].u = columns[1].u;  // two bodies claim the same velocities
  EXPECT_EQ(NewtonLayout::Band(39, columns, Chain(3, {0, 1, 2})).solver, NewtonSolver::kDense);
}

TEST(NewtonMatrixTest, BandStorageIsLapacksAndDropsWhatItCannotHold) {
  // 4 bodies in a chain: n = 52, half-bandwidth 25, LAPACK band storage with room for the fill.
  const int bodies = 4, n = 52;
  const NewtonLayout layout =
      NewtonLayout::Band(n, FreeColumns(bodies), Chain(bodies, {0, 1, 2, 3}));
  ASSERT_EQ(layout.solver, NewtonSolver::kBand);
  const int storage_upper = layout.lower + layout.upper;
  const int column_length = storage_upper + layout.lower + 1;
  std::vector<double> data(static_cast<size_t>(n) * column_length, -1.0);
  std::vector<double*> cols(n);
  for (int j = 0; j < n; ++j)
    cols[j] = data.data() + static_cast<size_t>(j) * column_length;
  NewtonMatrix matrix(layout, cols.data(), column_length, storage_upper);
  matrix.Clear();
  EXPECT_TRUE(std::all_of(data.begin(), data.end(), [](double x) {
    return x == 0.0;
  }));
  const std::vector<BodyColumns> columns = FreeColumns(bodies);
  // Row: body 0's first velocity; column: body 1's quaternion w (neighbours).
  const int row = columns[0].u, col = columns[1].q;
  matrix.Set(row, col, 2.5);
  EXPECT_EQ(matrix.Get(row, col), 2.5);
  const int i = layout.to_solver[row], j = layout.to_solver[col];
  EXPECT_EQ(cols[j][i - j + storage_upper], 2.5);
  // Body 0 and body 3 are three bodies apart: outside the band, dropped and counted.
  matrix.Set(columns[0].u, columns[3].q, 1.0);
  EXPECT_EQ(matrix.Get(columns[0].u, columns[3].q), 0.0);
  EXPECT_EQ(matrix.dropped(), 1);
  matrix.Set(columns[0].u, columns[3].q, 0.0);  // zeros are not counted
  EXPECT_EQ(matrix.dropped(), 1);
}

TEST(NewtonMatrixTest, DenseIsTheIdentityOrder) {
  const NewtonLayout layout = NewtonLayout::Dense(5);
  std::vector<double> data(25, 0.0);
  std::vector<double*> cols(5);
  for (int j = 0; j < 5; ++j)
    cols[j] = data.data() + 5 * j;
  NewtonMatrix matrix(layout, cols.data(), 5, 0);
  matrix.Set(4, 0, 7.0);
  EXPECT_EQ(data[4], 7.0);
  EXPECT_TRUE(layout.Holds(0, 4));
  EXPECT_EQ(matrix.dropped(), 0);
}

}  // namespace
}  // namespace dismantle
