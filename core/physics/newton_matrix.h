#pragma once
// Where the integrator keeps its Newton matrix I - gamma J. The state y of a check is Simbody's:
// every body's quaternion and position (q), then every body's velocities (u), so a body's 13
// coordinates are spread over the whole vector and J looks dense even though a body acts only
// on itself and on the bodies it touches. The solver sees y permuted instead: body after body,
// in an order along the contacts (reverse Cuthill-McKee), so that J is a band as wide as the
// farthest pair of touching bodies in that order, and CPodes factors it as a band (LAPACK
// dgbtrf: n b^2 work instead of n^3). Pure; no Simbody.

#include <cstdint>
#include <vector>

namespace dismantle {

/// Where a free body's coordinates sit in the state vector y = (q, u).
struct BodyColumns {
  int q = 0, nq = 0, u = 0, nu = 0;
};

/// The linear solver CPodes factors the Newton matrix with.
enum class NewtonSolver {
  kDense,  ///< LAPACK dgetrf on the whole matrix
  kBand,   ///< LAPACK dgbtrf on the band of the body-ordered matrix
};

/// The solver's order of the state and its matrix storage.
struct NewtonLayout {
  NewtonSolver solver = NewtonSolver::kDense;
  int n = 0;
  int upper = 0, lower = 0;    ///< half-bandwidths (kBand)
  std::vector<int> to_solver;  ///< state index -> solver index
  std::vector<int> to_state;   ///< solver index -> state index

  /// Identity order, dense storage.
  static NewtonLayout Dense(int n);
  /// Bodies in reverse Cuthill-McKee order of `touching` (an adjacency over the bodies of
  /// `columns`), each body's coordinates together; the half-bandwidth covers every touching
  /// pair. Dense (identity) when the columns do not cover the state exactly once.
  static NewtonLayout Band(int n, const std::vector<BodyColumns>& columns,
                           const std::vector<std::vector<bool>>& touching);
  /// Band when factoring the band costs less than a third of factoring the whole matrix, else
  /// dense: small systems and wide bands gain nothing from band storage.
  static NewtonLayout Cheapest(int n, const std::vector<BodyColumns>& columns,
                               const std::vector<std::vector<bool>>& touching);

  /// Entry (row, col), in solver indices, has storage.
  bool Holds(int row, int col) const {
    return solver == NewtonSolver::kDense || (row - col <= lower && col - row <= upper);
  }
};

/// Reverse Cuthill-McKee order of a symmetric adjacency: from a least-connected node, breadth
/// first, neighbours by increasing degree, reversed; every component in turn.
std::vector<int> ReverseCuthillMcKee(const std::vector<std::vector<bool>>& adjacency);

/// The Newton matrix storage CPodes hands to the Jacobian function, addressed in state indices.
/// Dense: column j at cols[j], entry i at cols[j][i]. Band (SUNDIALS' band matrix, LAPACK's
/// band layout): entry (i, j) at cols[j][i - j + storage_upper], storage_upper >= upper leaving
/// room for the LU's fill.
class NewtonMatrix {
 public:
  NewtonMatrix(const NewtonLayout& layout, double* const* cols, int column_length,
               int storage_upper)
      : layout_(layout),
        cols_(cols),
        column_length_(column_length),
        storage_upper_(storage_upper) {}

  /// Zeroes the whole storage.
  void Clear();
  /// Sets entry (row, col) of state indices. Entries outside the band are dropped and counted
  /// (an approximate Newton matrix costs iterations, not accuracy).
  void Set(int row, int col, double value) {
    const int i = layout_.to_solver[row], j = layout_.to_solver[col];
    if (!layout_.Holds(i, j)) {
      if (value != 0.0) ++dropped_;
      return;
    }
    At(i, j) = value;
  }
  /// Entry (row, col) of state indices; 0 outside the band.
  double Get(int row, int col) const {
    const int i = layout_.to_solver[row], j = layout_.to_solver[col];
    if (!layout_.Holds(i, j)) return 0.0;
    return const_cast<NewtonMatrix*>(this)->At(i, j);
  }
  /// Nonzero entries dropped because the band did not hold them.
  int64_t dropped() const { return dropped_; }

 private:
  double& At(int i, int j) {
    return layout_.solver == NewtonSolver::kDense ? cols_[j][i] : cols_[j][i - j + storage_upper_];
  }

  const NewtonLayout& layout_;
  double* const* cols_;
  int column_length_;
  int storage_upper_;
  int64_t dropped_ = 0;
};

}  // namespace dismantle
