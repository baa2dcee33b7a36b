// Cholesky factorisation L L^T = A of a small symmetric positive definite matrix (n <= MaxN),
// written out for the per-tick solves (the damped J^-T, the slave IK's normal equations, the
// translational inertia): Eigen's LLT of fixed-size 6x6 and 8x8 matrices runs its blocked
// dynamic-size loops and calls a general kernel for the solves. Header-only, no allocation.
#pragma once

#include <cmath>

#include "core/model/model.h"

namespace suture {

template <int MaxN>
struct SmallCholesky {
  int n = 0;
  double L[MaxN][MaxN];        // lower triangle: L[i][k], k <= i
  double inverse_diagonal[MaxN];

  // Factorises the n x n matrix a(i, j) (only its lower triangle is read). false when a pivot is
  // not positive or not finite: A is not numerically positive definite.
  template <typename Matrix>
  bool factor(const Matrix& a, int size) {
    n = size;
    for (int j = 0; j < n; ++j) {
      double d = a(j, j);
      for (int k = 0; k < j; ++k) d -= L[j][k] * L[j][k];
      if (!(d > 0.0) || !std::isfinite(d)) return false;
      const double l = std::sqrt(d);
      L[j][j] = l;
      const double inv = 1.0 / l;
      inverse_diagonal[j] = inv;
      for (int i = j + 1; i < n; ++i) {
        double s = a(i, j);
        for (int k = 0; k < j; ++k) s -= L[i][k] * L[j][k];
        L[i][j] = s * inv;
      }
    }
    return true;
  }

  // x = A^-1 b in place (b has n entries, indexable by b[i]).
  template <typename Vector>
  void solve_in_place(Vector& b) const {
    for (int i = 0; i < n; ++i) {
      double s = b[i];
      for (int k = 0; k < i; ++k) s -= L[i][k] * b[k];
      b[i] = s * inverse_diagonal[i];
    }
    for (int i = n - 1; i >= 0; --i) {
      double s = b[i];
      for (int k = i + 1; k < n; ++k) s -= L[k][i] * b[k];
      b[i] = s * inverse_diagonal[i];
    }
  }

  // trace(A^-1) = ||L^-1||_F^2, column by column of L^-1.
  double inverse_trace() const {
    double sum = 0.0;
    double y[MaxN];
    for (int c = 0; c < n; ++c) {
      for (int i = c; i < n; ++i) {
        double s = i == c ? 1.0 : 0.0;
        for (int k = c; k < i; ++k) s -= L[i][k] * y[k];
        y[i] = s * inverse_diagonal[i];
        sum += y[i] * y[i];
      }
    }
    return sum;
  }

  // sqrt(det A) = prod L_ii.
  double determinant_sqrt() const {
    double p = 1.0;
    for (int i = 0; i < n; ++i) p *= L[i][i];
    return p;
  }
};

}  // namespace suture
