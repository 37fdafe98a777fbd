#include "sim/dynamics/block_ldlt.h"

#include <Eigen/Cholesky>
#include <Eigen/OrderingMethods>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

#include "sim/dynamics/simd_pair.h"

#ifdef YS_SIMD_AVX2
#include <immintrin.h>
#endif

namespace sim {

namespace {

// The 3D kernels. A 3 x 3 block is stored by columns: L(r, i) as in BlockLdlt's value_, the
// blocks Y of the factorisation's scratch and the solve's vectors z by columns of 4 (the last
// the padding lane, whose value is never read). The update and the forward pass compute each
// element, per block, as
//   Y(j, m) -= (L(j, 0) X(0, m) + L(j, 1) X(1, m)) + L(j, 2) X(2, m)   (forward: Y, X = z),
// and the backward pass sums as given there; the SSE2 and AVX2 forms of each do exactly that.
// The AVX2 loads of L's columns take one value beyond each (the next column's first, or past the
// last block: value_ has a spare one), which lands in the padding lane.

using simd::Pair;
using simd::splat;

// Y_r -= L(r, i) X over the blocks p in [begin, end) of column i (r = row[p]), X the columns of
// Y_i.
void update_sse2(double* __restrict y, const int* __restrict row, const double* __restrict value,
                 int begin, int end, const double* __restrict x) {
  Pair b[3][3];
  for (int c = 0; c < 3; ++c) {
    for (int m = 0; m < 3; ++m) b[c][m] = splat(x[4 * m + c]);
  }
  for (int p = begin; p < end; ++p) {
    const double* v = value + 9 * p;
    double* t = y + 12 * row[p];
    const Pair l0 = simd::load(v);
    const Pair l1 = simd::load(v + 3);
    const Pair l2 = simd::load(v + 6);
    for (int m = 0; m < 3; ++m) {
      simd::store(t + 4 * m,
                  simd::load(t + 4 * m) - ((l0 * b[0][m] + l1 * b[1][m]) + l2 * b[2][m]));
      t[4 * m + 2] -= (v[2] * x[4 * m] + v[5] * x[4 * m + 1]) + v[8] * x[4 * m + 2];
    }
  }
}

// The forward pass over the n columns (start: where each column's blocks begin): z_r -= L(r, i)
// z_i over the blocks of each column i, columns in order. A column whose z_i is zero subtracts
// nothing (only zeros, whose sign no later operation reads) and is skipped: a correction
// column's right-hand side has two particles, and z stays zero outside their ancestors in the
// elimination tree, about half of L's blocks in 3D N = 512 (the dense tail is on every path).
void forward_sse2(double* __restrict z, const int* __restrict start, const int* __restrict row,
                  const double* __restrict value, int n) {
  for (int i = 0; i < n; ++i) {
    const double zi0 = z[4 * i];
    const double zi1 = z[4 * i + 1];
    const double zi2 = z[4 * i + 2];
    if (zi0 == 0.0 && zi1 == 0.0 && zi2 == 0.0) continue;
    const Pair a0 = splat(zi0);
    const Pair a1 = splat(zi1);
    const Pair a2 = splat(zi2);
    for (int p = start[i]; p < start[i + 1]; ++p) {
      const double* v = value + 9 * p;
      double* t = z + 4 * row[p];
      simd::store(t, simd::load(t) -
                         ((simd::load(v) * a0 + simd::load(v + 3) * a1) + simd::load(v + 6) * a2));
      t[2] -= (v[2] * zi0 + v[5] * zi1) + v[8] * zi2;
    }
  }
}

// The backward pass, columns from the last: z_i -= L(r, i)^T z_r summed over the blocks of
// column i. Each z_i(j) takes the sum of its three terms' sums over the blocks, in the order
//   z_i(j) -= (S(0, j) + S(1, j)) + S(2, j),   S(c, j) = sum over the blocks, in order, of
//   L(c, j) z_r(c),
// so that a register holds a column of L and its products with z_r, lane by lane (no
// transposition of the blocks).
void backward_sse2(double* __restrict z, const int* __restrict start, const int* __restrict row,
                   const double* __restrict value, int n) {
  for (int i = n - 1; i >= 0; --i) {
    Pair s01[3] = {};   // S(0, j), S(1, j)
    double s2[3] = {};  // S(2, j)
    for (int p = start[i]; p < start[i + 1]; ++p) {
      const double* v = value + 9 * p;
      const double* t = z + 4 * row[p];
      const Pair t01 = simd::load(t);
      for (int j = 0; j < 3; ++j) {
        s01[j] += simd::load(v + 3 * j) * t01;
        s2[j] += v[3 * j + 2] * t[2];
      }
    }
    for (int j = 0; j < 3; ++j) z[4 * i + j] -= (s01[j][0] + s01[j][1]) + s2[j];
  }
}

#ifdef YS_SIMD_AVX2
[[gnu::target("avx2")]] void update_avx2(double* __restrict y, const int* __restrict row,
                                         const double* __restrict value, int begin, int end,
                                         const double* __restrict x) {
  __m256d b[3][3];
  for (int c = 0; c < 3; ++c) {
    for (int m = 0; m < 3; ++m) b[c][m] = _mm256_broadcast_sd(x + 4 * m + c);
  }
  for (int p = begin; p < end; ++p) {
    const double* v = value + 9 * p;
    double* t = y + 12 * row[p];
    const __m256d l0 = _mm256_loadu_pd(v);
    const __m256d l1 = _mm256_loadu_pd(v + 3);
    const __m256d l2 = _mm256_loadu_pd(v + 6);
    for (int m = 0; m < 3; ++m) {
      const __m256d sum =
          _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(l0, b[0][m]), _mm256_mul_pd(l1, b[1][m])),
                        _mm256_mul_pd(l2, b[2][m]));
      _mm256_storeu_pd(t + 4 * m, _mm256_sub_pd(_mm256_loadu_pd(t + 4 * m), sum));
    }
  }
}

[[gnu::target("avx2")]] void forward_avx2(double* __restrict z, const int* __restrict start,
                                          const int* __restrict row, const double* __restrict value,
                                          int n) {
  for (int i = 0; i < n; ++i) {
    if (z[4 * i] == 0.0 && z[4 * i + 1] == 0.0 && z[4 * i + 2] == 0.0) continue;
    const __m256d a0 = _mm256_broadcast_sd(z + 4 * i);
    const __m256d a1 = _mm256_broadcast_sd(z + 4 * i + 1);
    const __m256d a2 = _mm256_broadcast_sd(z + 4 * i + 2);
    for (int p = start[i]; p < start[i + 1]; ++p) {
      const double* v = value + 9 * p;
      double* t = z + 4 * row[p];
      const __m256d sum = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(_mm256_loadu_pd(v), a0),
                                                      _mm256_mul_pd(_mm256_loadu_pd(v + 3), a1)),
                                        _mm256_mul_pd(_mm256_loadu_pd(v + 6), a2));
      _mm256_storeu_pd(t, _mm256_sub_pd(_mm256_loadu_pd(t), sum));
    }
  }
}

[[gnu::target("avx2")]] void backward_avx2(double* __restrict z, const int* __restrict start,
                                           const int* __restrict row,
                                           const double* __restrict value, int n) {
  for (int i = n - 1; i >= 0; --i) {
    __m256d s0 = _mm256_setzero_pd();  // lane c: S(c, 0)
    __m256d s1 = _mm256_setzero_pd();
    __m256d s2 = _mm256_setzero_pd();
    for (int p = start[i]; p < start[i + 1]; ++p) {
      const double* v = value + 9 * p;
      const __m256d t = _mm256_loadu_pd(z + 4 * row[p]);
      s0 = _mm256_add_pd(s0, _mm256_mul_pd(_mm256_loadu_pd(v), t));
      s1 = _mm256_add_pd(s1, _mm256_mul_pd(_mm256_loadu_pd(v + 3), t));
      s2 = _mm256_add_pd(s2, _mm256_mul_pd(_mm256_loadu_pd(v + 6), t));
    }
    alignas(32) double s[3][4];
    _mm256_store_pd(s[0], s0);
    _mm256_store_pd(s[1], s1);
    _mm256_store_pd(s[2], s2);
    for (int j = 0; j < 3; ++j) z[4 * i + j] -= (s[j][0] + s[j][1]) + s[j][2];
  }
}
#endif

struct Kernels3 {
  void (*update)(double*, const int*, const double*, int, int, const double*);
  void (*forward)(double*, const int*, const int*, const double*, int);
  void (*backward)(double*, const int*, const int*, const double*, int);
};

Kernels3 kernels3(bool avx2) {
#ifdef YS_SIMD_AVX2
  if (avx2) return {update_avx2, forward_avx2, backward_avx2};
#endif
  (void)avx2;
  return {update_sse2, forward_sse2, backward_sse2};
}

}  // namespace

template <int D>
void BlockLdlt<D>::use_avx2(bool on) {
  // Only 3D has kernels of its own: in 2D a block column fills an SSE2 register, and Eigen's
  // products are the kernels.
  avx2_ = on && D == 3 && simd::cpu_has_avx2();
}

template <int D>
template <typename M>
void BlockLdlt<D>::Pivot::apply(M& y) const {
  for (int c = 0; c < y.cols(); ++c) {
    auto v = y.col(c);
    // In registers: the permutation as a gather and a scatter (through the transpositions,
    // swaps of entries in memory whose indices are known only at run time, each load would wait
    // for the store before it). The same operations on the same values.
    double w[D];
    for (int i = 0; i < D; ++i) w[i] = v[gather[i]];
    for (int i = 1; i < D; ++i) {
      for (int k = 0; k < i; ++k) w[i] -= l(i, k) * w[k];
    }
    for (int i = 0; i < D; ++i) w[i] *= inverse_d[i];
    for (int i = D - 2; i >= 0; --i) {
      for (int k = i + 1; k < D; ++k) w[i] -= l(k, i) * w[k];
    }
    for (int i = 0; i < D; ++i) v[gather[i]] = w[i];
  }
}

template <int D>
void BlockLdlt<D>::order(const std::vector<int>& block_start, const std::vector<int>& block_row) {
  const int n = static_cast<int>(block_start.size()) - 1;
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
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> permutation;
  Eigen::AMDOrdering<int>()(graph, permutation);
  old_of_.assign(permutation.indices().data(), permutation.indices().data() + n);
  ++orderings_;
}

template <int D>
void BlockLdlt<D>::symbolic(const Eigen::SparseMatrix<double>& lower,
                            const std::vector<int>& block_start,
                            const std::vector<int>& block_row) {
  const int n = n_;
  const int* outer = lower.outerIndexPtr();
  const int* inner = lower.innerIndexPtr();
  const int* nnz = lower.innerNonZeroPtr();
  auto column_end = [&](int c) { return nnz ? outer[c] + nnz[c] : outer[c + 1]; };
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
}

template <int D>
void BlockLdlt<D>::analyze(const Eigen::SparseMatrix<double>& lower, bool keep_ordering) {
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
  // The kept ordering, unless the factorisation it gives costs kReorderGrowth times what the
  // ordering's own pattern cost.
  const bool keep = keep_ordering && static_cast<int>(old_of_.size()) == n && ordered_flops_ > 0.0;
  bool ordered = !keep;
  if (ordered) order(block_start, block_row);
  symbolic(lower, block_start, block_row);
  if (!ordered && factor_flops_ > kReorderGrowth * ordered_flops_) {
    order(block_start, block_row);
    symbolic(lower, block_start, block_row);
    ordered = true;
  }
  if (ordered) ordered_flops_ = factor_flops_;
  row_.resize(column_start_[n]);
  value_.resize(column_start_[n] + 1);  // + 1: the AVX2 kernels read one value past a block
  value_.back().setZero();
  pivot_.resize(n);
  y_.assign(static_cast<std::size_t>(n) * D * kLanes, 0.0);
  pattern_.resize(n);
  filled_.resize(n);
  z_.assign(static_cast<std::size_t>(n) * kLanes, 0.0);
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
  std::fill(y_.begin(), y_.end(), 0.0);
  const Kernels3 kernel = kernels3(avx2_);
  constexpr int kBlock = D * kLanes;  // doubles per block of y
  // Through local pointers, as in solve(): a store through a member's array would make the
  // compiler reload every array's address after it.
  double* const y = y_.data();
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
      {
        // A(i, k): rows of particle i, columns of k.
        const Block& a = upper_value_[p];
        double* const t = y + kBlock * i;
        for (int c = 0; c < D; ++c) {
          for (int r = 0; r < D; ++r) t[kLanes * c + r] += a(r, c);
        }
      }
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
      double* const ti = y + kBlock * i;
      double x[kBlock];
      std::memcpy(x, ti, sizeof x);
      std::fill(ti, ti + kBlock, 0.0);
      Block yi;  // D_i L(k, i)^T
      for (int c = 0; c < D; ++c) {
        for (int r = 0; r < D; ++r) yi(r, c) = x[kLanes * c + r];
      }
      const int begin = start[i];
      const int end = begin + filled[i];
      if constexpr (D == 3) {
        kernel.update(y, row, value->data(), begin, end, x);
      } else {
        for (int p = begin; p < end; ++p) {
          Eigen::Map<Block>(y + kBlock * row[p]).noalias() -= value[p] * yi;
        }
      }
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
    // P's transpositions, applied in order to the identity: (P v)_j = v[gather[j]].
    for (int j = 0; j < D; ++j) pivot.gather[j] = j;
    for (int j = 0; j < D; ++j)
      std::swap(pivot.gather[j], pivot.gather[ldlt.transpositionsP().indices()[j]]);
  }
  return true;
}

template <int D>
void BlockLdlt<D>::solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const {
  const int n = n_;
  // Through local pointers: a store into z_ through the member would make the compiler reload
  // the arrays' addresses for every block (the store might have changed them).
  double* const z = z_.data();
  const int* const start = column_start_.data();
  const int* const row = row_.data();
  using Particle = Eigen::Map<BlockVector, D == 2 ? Eigen::Aligned16 : Eigen::Unaligned>;
  for (int k = 0; k < n; ++k) Particle(z + kLanes * k) = b.template segment<D>(D * old_of_[k]);
  if constexpr (D == 3) {
    const Kernels3 kernel = kernels3(avx2_);
    kernel.forward(z, start, row, value_.data()->data(), n);  // L z = P b
    for (int k = 0; k < n; ++k) {
      Particle zk(z + kLanes * k);
      pivot_[k].apply(zk);
    }
    kernel.backward(z, start, row, value_.data()->data(), n);  // L^T z = D^-1 L^-1 P b
  } else {
    // 2D: Eigen's products (z has no padding there).
    const Block* const value = value_.data();
    for (int i = 0; i < n; ++i) {
      const BlockVector zi = Particle(z + D * i);
      for (int p = start[i]; p < start[i + 1]; ++p) {
        Particle(z + D * row[p]).noalias() -= value[p] * zi;
      }
    }
    for (int k = 0; k < n; ++k) {
      Particle zk(z + D * k);
      pivot_[k].apply(zk);
    }
    for (int i = n - 1; i >= 0; --i) {
      BlockVector s = Particle(z + D * i);
      for (int p = start[i]; p < start[i + 1]; ++p) {
        s.noalias() -= value[p].transpose() * Particle(z + D * row[p]);
      }
      Particle(z + D * i) = s;
    }
  }
  x.resize(D * n);
  for (int k = 0; k < n; ++k) x.template segment<D>(D * old_of_[k]) = Particle(z + kLanes * k);
}

template class BlockLdlt<2>;
template class BlockLdlt<3>;

}  // namespace sim
