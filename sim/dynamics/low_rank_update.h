// Solves with a kept factorisation of M, corrected by a few sparse rank-one terms (Woodbury):
//
//   (M + W S W^T)^-1 b = M^-1 b - Z C^-1 Z^T b,   Z = M^-1 W,   C = S + W^T Z,
//
// W = [w_1 .. w_k] sparse columns, S = diag(s_k) with s_k = +1 or -1. What it is for: Newton
// keeps a factorisation of an earlier contact Hessian as the preconditioner of conjugate
// gradients. Each contact made or broken since then moves H by a block of its own, which costs
// PCG about one iteration per contact for as long as the factorisation is kept (measured, 3D
// N = 512, p~ = 0.05: 2-3 iterations with no contact changed, 11 with eight). Correcting the
// preconditioner by those blocks keeps PCG at the iterations of a fresh factorisation, for one
// solve per column when the column is added.
//
// What it does not do: solve with M (the caller supplies z = M^-1 w), or decide which columns to
// keep. Each column carries a tag; the caller keeps the columns of the tags it still needs.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <utility>
#include <vector>

namespace sim {

class LowRankUpdate {
 public:
  struct Column {
    std::uint64_t tag = 0;
    double sign = 1.0;                          // s: +1 adds w w^T, -1 subtracts it
    std::vector<std::pair<int, double>> entry;  // the non-zeros of w: (row, value)
    Eigen::VectorXd z;                          // M^-1 w
  };

  void clear() {
    columns_.clear();
    ready_ = true;
  }
  bool empty() const { return columns_.empty(); }
  int size() const { return static_cast<int>(columns_.size()); }
  const std::vector<Column>& columns() const { return columns_; }
  // Whether correct() may be called: the last refresh() succeeded and no column changed since.
  bool ready() const { return ready_; }

  // Appends a column (refresh() before the next correct()).
  void add(Column c) {
    columns_.push_back(std::move(c));
    ready_ = false;
  }
  // Drops every column whose tag keep(tag) rejects; true if any was dropped.
  template <typename Keep>
  bool retain(Keep keep) {
    const std::size_t before = columns_.size();
    std::erase_if(columns_, [&](const Column& c) { return !keep(c.tag); });
    if (columns_.size() != before) ready_ = false;
    return columns_.size() != before;
  }

  // Forms and decomposes C. M being positive definite, M + W S W^T is positive definite exactly
  // when C has as many negative eigenvalues as S (Sylvester's law of inertia, through the Schur
  // complements of [M W; W^T -S]). False if it is not, or if C is singular to working precision:
  // the caller should refactorise instead (correct() may not be called until a refresh succeeds:
  // ready()).
  // NOTE: C is scaled symmetrically to a unit diagonal first. A pair made with a rattler (a
  // particle that only the tiny shift held) has w^T M^-1 w ~ 1 / shift ~ 1e10, while a pair
  // broken that leaves a particle so held has C_kk ~ -shift: both are exact, and meaningful,
  // and only the scaled C tells a true near-dependence of the columns from them.
  bool refresh();

  // x holds M^-1 b on entry and (M + W S W^T)^-1 b on return (Z^T b is W^T x, a sparse
  // product, M being symmetric, so b itself is not needed). Needs refresh() after the last
  // change of columns.
  void correct(Eigen::VectorXd& x);

 private:
  std::vector<Column> columns_;
  Eigen::VectorXd scale_;           // C = diag(1 / scale_) C~ diag(1 / scale_), C~_kk = +-1
  Eigen::MatrixXd vectors_;         // C~ = V diag(lambda) V^T
  Eigen::VectorXd inverse_values_;  // 1 / lambda
  Eigen::VectorXd t_;
  bool ready_ = true;
};

}  // namespace sim
