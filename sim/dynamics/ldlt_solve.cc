#include "sim/dynamics/ldlt_solve.h"

#include <algorithm>
#include <cstddef>

namespace sim {

void ChainedLdltSolve::prepare(const SparseLdlt& factor) {
  // L is stored strictly lower (the unit diagonal is implicit), rows sorted within a column.
  const auto& l = factor.matrixL().nestedExpression();
  const int n = static_cast<int>(l.cols());
  const int* outer = l.outerIndexPtr();
  const int* inner = l.innerIndexPtr();
  auto continues = [&](int j) {  // column j + 1 continues the chain of column j
    if (j + 1 >= n) return false;
    const int below = outer[j + 2] - outer[j + 1];
    if (outer[j + 1] - outer[j] != below + 1 || inner[outer[j]] != j + 1) return false;
    return std::equal(inner + outer[j] + 1, inner + outer[j + 1], inner + outer[j + 1]);
  };
  chain_start_.clear();
  for (int j = 0; j < n;) {
    chain_start_.push_back(j);
    int width = 1;
    while (width < kMaxChain && continues(j + width - 1)) ++width;
    j += width;
  }
  chain_start_.push_back(n);
  inverse_pivots_ = factor.vectorD().cwiseInverse();
}

void ChainedLdltSolve::solve(const SparseLdlt& factor, const Eigen::VectorXd& b,
                             Eigen::VectorXd& x) {
  const auto& l = factor.matrixL().nestedExpression();
  const int n = static_cast<int>(l.cols());
  const int* outer = l.outerIndexPtr();
  const int* inner = l.innerIndexPtr();
  const double* v = l.valuePtr();
  const int* perm = factor.permutationP().indices().data();
  const int* chain = chain_start_.data();
  const std::size_t chains = chain_start_.size() - 1;
  // Chain c: its first column j, its width, and the m rows r[0..m) below it that all its columns
  // share (the first entries of a chain's columns are the chain's own rows).
  struct ChainRows {
    int j;
    int width;
    const int* r;
    int m;
  };
  const auto chain_rows = [&](std::size_t c) {
    const int j = chain[c];
    const int last = chain[c + 1] - 1;
    return ChainRows{j, last - j + 1, inner + outer[last], outer[last + 1] - outer[last]};
  };
  scratch_.resize(n);
  double* z = scratch_.data();
  for (int i = 0; i < n; ++i) z[perm[i]] = b[i];
  // L z = P b.
  for (std::size_t c = 0; c < chains; ++c) {
    const auto [j, width, r, m] = chain_rows(c);
    switch (width) {
      case 1: {
        const double z0 = z[j];
        const double* v0 = v + outer[j];
        for (int q = 0; q < m; ++q) z[r[q]] -= v0[q] * z0;
        break;
      }
      case 2: {
        const double z0 = z[j];
        const double z1 = (z[j + 1] -= v[outer[j]] * z0);
        const double* v0 = v + outer[j] + 1;
        const double* v1 = v + outer[j + 1];
        for (int q = 0; q < m; ++q) z[r[q]] -= v0[q] * z0 + v1[q] * z1;
        break;
      }
      default: {
        const double z0 = z[j];
        const double z1 = (z[j + 1] -= v[outer[j]] * z0);
        const double z2 = (z[j + 2] -= v[outer[j] + 1] * z0 + v[outer[j + 1]] * z1);
        const double* v0 = v + outer[j] + 2;
        const double* v1 = v + outer[j + 1] + 1;
        const double* v2 = v + outer[j + 2];
        for (int q = 0; q < m; ++q) z[r[q]] -= v0[q] * z0 + v1[q] * z1 + v2[q] * z2;
        break;
      }
    }
  }
  for (int j = 0; j < n; ++j) z[j] *= inverse_pivots_[j];
  // L^T z = D^-1 L^-1 P b, chains in reverse.
  for (std::size_t c = chains; c-- > 0;) {
    const auto [j, width, r, m] = chain_rows(c);
    switch (width) {
      case 1: {
        const double* v0 = v + outer[j];
        double s0 = 0.0;
        for (int q = 0; q < m; ++q) s0 += v0[q] * z[r[q]];
        z[j] -= s0;
        break;
      }
      case 2: {
        const double* v0 = v + outer[j] + 1;
        const double* v1 = v + outer[j + 1];
        double s0 = 0.0, s1 = 0.0;
        for (int q = 0; q < m; ++q) {
          const double zr = z[r[q]];
          s0 += v0[q] * zr;
          s1 += v1[q] * zr;
        }
        const double z1 = (z[j + 1] -= s1);
        z[j] -= s0 + v[outer[j]] * z1;
        break;
      }
      default: {
        const double* v0 = v + outer[j] + 2;
        const double* v1 = v + outer[j + 1] + 1;
        const double* v2 = v + outer[j + 2];
        double s0 = 0.0, s1 = 0.0, s2 = 0.0;
        for (int q = 0; q < m; ++q) {
          const double zr = z[r[q]];
          s0 += v0[q] * zr;
          s1 += v1[q] * zr;
          s2 += v2[q] * zr;
        }
        const double z2 = (z[j + 2] -= s2);
        const double z1 = (z[j + 1] -= s1 + v[outer[j + 1]] * z2);
        z[j] -= s0 + v[outer[j]] * z1 + v[outer[j] + 1] * z2;
        break;
      }
    }
  }
  x.resize(n);
  for (int i = 0; i < n; ++i) x[i] = z[perm[i]];
}

}  // namespace sim
