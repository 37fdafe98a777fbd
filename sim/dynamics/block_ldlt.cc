#include "sim/dynamics/block_ldlt.h"

#include <Eigen/Cholesky>
#include <Eigen/OrderingMethods>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace sim {

template <int D>
template <typename M>
void BlockLdlt<D>::Pivot::apply(M& y) const {
  for (int c = 0; c < y.cols(); ++c) {
    auto v = y.col(c);
    for (int i = 0; i < D; ++i) std::swap(v[i], v[transposition[i]]);
    for (int i = 1; i < D; ++i) {
      for (int k = 0; k < i; ++k) v[i] -= l(i, k) * v[k];
    }
    for (int i = 0; i < D; ++i) v[i] *= inverse_d[i];
    for (int i = D - 2; i >= 0; --i) {
      for (int k = i + 1; k < D; ++k) v[i] -= l(k, i) * v[k];
    }
    for (int i = D - 1; i >= 0; --i) std::swap(v[i], v[transposition[i]]);
  }
}

template <int D>
void BlockLdlt<D>::analyze(const Eigen::SparseMatrix<double>& lower) {
  const int m = static_cast<int>(lower.rows());
  if (lower.cols() != m || m % D != 0) {
    throw std::invalid_argument("BlockLdlt: a square matrix of D N rows is needed, got " +
                                std::to_string(lower.rows()) + " x " +
                                std::to_string(lower.cols()));
  }
  const int n = m / D;
  n_ = n;
  const int* outer = lower.outerIndexPtr();
  const int* inner = lower.innerIndexPtr();
  const int* nnz = lower.innerNonZeroPtr();  // null when compressed
  auto column_end = [&](int c) { return nnz ? outer[c] + nnz[c] : outer[c + 1]; };

  // The lower block pattern, by block columns (old numbering), and the graph for AMD.
  std::vector<int> block_start(n + 1, 0);
  std::vector<int> block_row;
  std::vector<int> mark(n, -1);
  for (int b = 0; b < n; ++b) {
    block_start[b] = static_cast<int>(block_row.size());
    for (int c = D * b; c < D * b + D; ++c) {
      for (int q = outer[c]; q < column_end(c); ++q) {
        const int a = inner[q] / D;
        if (a < b) {
          throw std::invalid_argument("BlockLdlt: an entry above the diagonal");
        }
        if (mark[a] != b) {
          mark[a] = b;
          block_row.push_back(a);
        }
      }
    }
  }
  block_start[n] = static_cast<int>(block_row.size());
  {
    std::vector<Eigen::Triplet<double>> edges;
    edges.reserve(2 * block_row.size());
    for (int b = 0; b < n; ++b) {
      edges.emplace_back(b, b, 1.0);
      for (int q = block_start[b]; q < block_start[b + 1]; ++q) {
        const int a = block_row[q];
        if (a == b) continue;
        edges.emplace_back(a, b, 1.0);
        edges.emplace_back(b, a, 1.0);
      }
    }
    Eigen::SparseMatrix<double> graph(n, n);
    graph.setFromTriplets(edges.begin(), edges.end());
    Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> order;
    Eigen::AMDOrdering<int>()(graph, order);
    old_of_.assign(order.indices().data(), order.indices().data() + n);
  }
  std::vector<int> new_of(n);
  for (int k = 0; k < n; ++k) new_of[old_of_[k]] = k;

  // Blocks above the diagonal, by new columns: column hi, row lo < hi.
  upper_start_.assign(n + 1, 0);
  for (int b = 0; b < n; ++b) {
    for (int q = block_start[b]; q < block_start[b + 1]; ++q) {
      const int a = block_row[q];
      if (a != b) ++upper_start_[std::max(new_of[a], new_of[b]) + 1];
    }
  }
  for (int k = 0; k < n; ++k) upper_start_[k + 1] += upper_start_[k];
  const int upper_blocks = upper_start_[n];
  upper_row_.resize(upper_blocks);
  upper_value_.resize(upper_blocks);
  diagonal_in_.resize(n);
  std::vector<int> slot_of(block_row.size());  // slot of each lower block (old numbering)
  {
    std::vector<int> next(upper_start_.begin(), upper_start_.end() - 1);
    for (int b = 0; b < n; ++b) {
      for (int q = block_start[b]; q < block_start[b + 1]; ++q) {
        const int a = block_row[q];
        if (a == b) {
          slot_of[q] = upper_blocks + new_of[b];
          continue;
        }
        const int hi = std::max(new_of[a], new_of[b]);
        const int lo = std::min(new_of[a], new_of[b]);
        slot_of[q] = next[hi];
        upper_row_[next[hi]++] = lo;
      }
    }
  }
  // Where each scalar non-zero goes.
  target_.resize(lower.nonZeros());
  std::vector<int> position(n, -1);
  int t = 0;
  for (int b = 0; b < n; ++b) {
    for (int q = block_start[b]; q < block_start[b + 1]; ++q) position[block_row[q]] = q;
    for (int c = D * b; c < D * b + D; ++c) {
      for (int q = outer[c]; q < column_end(c); ++q) {
        const int r = inner[q];
        const int a = r / D;
        const int slot = slot_of[position[a]];
        const int ri = r % D;
        const int ci = c % D;
        Target& target = target_[t++];
        target.slot = slot;
        if (a == b) {
          target.index = ri + D * ci;
          target.mirror = ri == ci ? -1 : ci + D * ri;
        } else {
          // The block is stored as rows of the particle eliminated first.
          target.index = new_of[a] < new_of[b] ? ri + D * ci : ci + D * ri;
          target.mirror = -1;
        }
      }
    }
  }
  target_.resize(t);

  // Elimination tree and column counts (Davis's LDL symbolic).
  parent_.assign(n, -1);
  flag_.assign(n, -1);
  std::vector<int> count(n, 0);
  for (int k = 0; k < n; ++k) {
    flag_[k] = k;
    for (int p = upper_start_[k]; p < upper_start_[k + 1]; ++p) {
      for (int i = upper_row_[p]; flag_[i] != k; i = parent_[i]) {
        if (parent_[i] == -1) parent_[i] = k;
        ++count[i];
        flag_[i] = k;
      }
    }
  }
  column_start_.assign(n + 1, 0);
  factor_flops_ = 0.0;
  solve_flops_ = 0.0;
  for (int i = 0; i < n; ++i) {
    column_start_[i + 1] = column_start_[i] + count[i];
    const double c = count[i];
    factor_flops_ += c * c * D * D * D;
    solve_flops_ += 2.0 * c * D * D;
  }
  solve_flops_ += static_cast<double>(n) * D * D;
  row_.resize(column_start_[n]);
  value_.resize(column_start_[n]);
  pivot_.resize(n);
  y_.assign(n, Block::Zero());
  pattern_.resize(n);
  filled_.resize(n);
  z_.resize(n);
}

template <int D>
bool BlockLdlt<D>::factorize(const Eigen::SparseMatrix<double>& lower) {
  const int n = n_;
  const int upper_blocks = static_cast<int>(upper_row_.size());
  if (lower.rows() != D * n || static_cast<std::size_t>(lower.nonZeros()) != target_.size()) {
    throw std::invalid_argument("BlockLdlt: factorize() with a pattern other than analyze()'s");
  }
  for (auto& b : upper_value_) b.setZero();
  for (auto& b : diagonal_in_) b.setZero();
  {
    const int* outer = lower.outerIndexPtr();
    const int* nnz = lower.innerNonZeroPtr();
    const double* v = lower.valuePtr();
    int t = 0;
    for (int c = 0; c < D * n; ++c) {
      const int end = nnz ? outer[c] + nnz[c] : outer[c + 1];
      for (int q = outer[c]; q < end; ++q) {
        const Target& target = target_[t++];
        Block& block = target.slot < upper_blocks ? upper_value_[target.slot]
                                                  : diagonal_in_[target.slot - upper_blocks];
        block.data()[target.index] = v[q];
        if (target.mirror >= 0) block.data()[target.mirror] = v[q];
      }
    }
  }
  non_positive_ = 0;
  std::fill(flag_.begin(), flag_.end(), -1);
  std::fill(filled_.begin(), filled_.end(), 0);
  for (auto& y : y_) y.setZero();
  // Through local pointers, as in solve(): a store through a member's array would make the
  // compiler reload every array's address after it.
  Block* const y = y_.data();
  int* const row = row_.data();
  Block* const value = value_.data();
  int* const flag = flag_.data();
  int* const pattern = pattern_.data();
  int* const filled = filled_.data();
  const int* const parent = parent_.data();
  const int* const start = column_start_.data();
  for (int k = 0; k < n; ++k) {
    // Row k of L: the pattern is the rows reachable from A(:, k) up the elimination tree.
    int top = n;
    flag[k] = k;
    for (int p = upper_start_[k]; p < upper_start_[k + 1]; ++p) {
      int i = upper_row_[p];
      y[i] += upper_value_[p];  // A(i, k): rows of particle i, columns of k
      int len = 0;
      for (; flag[i] != k; i = parent[i]) {
        pattern[len++] = i;
        flag[i] = k;
      }
      while (len > 0) pattern[--top] = pattern[--len];
    }
    Block dk = diagonal_in_[k];
    for (; top < n; ++top) {
      const int i = pattern[top];
      const Block yi = y[i];  // D_i L(k, i)^T
      y[i].setZero();
      const int begin = start[i];
      const int end = begin + filled[i];
      for (int p = begin; p < end; ++p) y[row[p]].noalias() -= value[p] * yi;
      Block di_yi = yi;  // D_i^-1 yi = L(k, i)^T
      pivot_[i].apply(di_yi);
      const Block lki = di_yi.transpose();
      dk.noalias() -= lki * yi;
      row[end] = k;
      value[end] = lki;
      ++filled[i];
    }
    const Eigen::LDLT<Block> ldlt(0.5 * (dk + dk.transpose()));
    const BlockVector d = ldlt.vectorD();
    for (int j = 0; j < D; ++j) {
      if (!(d[j] != 0.0) || !std::isfinite(d[j])) return false;
      non_positive_ += !(d[j] > 0.0);
    }
    Pivot& pivot = pivot_[k];
    pivot.l = ldlt.matrixL();
    pivot.inverse_d = d.cwiseInverse();
    for (int j = 0; j < D; ++j) pivot.transposition[j] = ldlt.transpositionsP().indices()[j];
  }
  return true;
}

template <int D>
void BlockLdlt<D>::solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const {
  const int n = n_;
  // Through local pointers: a store into z_ through the member would make the compiler reload
  // the arrays' addresses for every block (the store might have changed them).
  BlockVector* const z = z_.data();
  const int* const start = column_start_.data();
  const int* const row = row_.data();
  const Block* const value = value_.data();
  for (int k = 0; k < n; ++k) z[k] = b.template segment<D>(D * old_of_[k]);
  // L z = P b.
  for (int i = 0; i < n; ++i) {
    const BlockVector zi = z[i];
    for (int p = start[i]; p < start[i + 1]; ++p) z[row[p]].noalias() -= value[p] * zi;
  }
  for (int k = 0; k < n; ++k) pivot_[k].apply(z[k]);
  // L^T z = D^-1 L^-1 P b.
  for (int i = n - 1; i >= 0; --i) {
    BlockVector s = z[i];
    for (int p = start[i]; p < start[i + 1]; ++p) s.noalias() -= value[p].transpose() * z[row[p]];
    z[i] = s;
  }
  x.resize(D * n);
  for (int k = 0; k < n; ++k) x.template segment<D>(D * old_of_[k]) = z[k];
}

template class BlockLdlt<2>;
template class BlockLdlt<3>;

}  // namespace sim
