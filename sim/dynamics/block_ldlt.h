// Sparse L D L^T factorisation of a contact Hessian by particle blocks.
//
// The Hessian of N particles in d dimensions is made of d x d blocks, one per touching pair and
// one per particle, so its factor is too: P H P^T = L D L^T with P a permutation of particles
// (AMD on the graph of touching pairs), L unit block lower triangular and D block diagonal.
// Elimination goes particle by particle, up-looking (row k of L from the rows of the elimination
// tree below it, as in Davis's LDL). Every indexed operation is a d x d block product (8 or 27
// multiply-adds per index read, against 1 for a scalar factorisation), so where the factor
// fills in (3D) the loops run at the speed of small dense products instead of indirect
// addressing.
//
// In 3D the block products of the factorisation and of the solves run in kernels of their own,
// by SSE2 or, where the processor has it, by 256-bit AVX2 (a block column, padded to 4 doubles,
// per register). Both compute every element by the same IEEE operations in the same order (no
// fused multiply-add), so the choice changes the speed, never the bits: a run gives the same
// results on every x86-64. In 2D a block column fills an SSE2 register, and Eigen's products are
// the kernels.
//
// What it is for: Newton's factorisations and the solves of its preconditioner. The inertia of
// H is that of D (Sylvester): non_positive_pivots() counts the non-positive pivots of the
// scalar L D L^T of each diagonal block, which is H's count of non-positive eigenvalues.
// What it does not do: pivot between particles (only within a pivot block; a zero pivot fails
// the factorisation), or change the pattern without analyze().
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <array>
#include <vector>

#include "sim/dynamics/simd_pair.h"

namespace sim {

template <int D>
class BlockLdlt {
 public:
  using Block = Eigen::Matrix<double, D, D>;
  using BlockVector = Eigen::Matrix<double, D, 1>;

  // The AVX2 kernels if `on` and the processor has them (the default), else SSE2: the same
  // results bit for bit (for tests and benchmarks). Always off in 2D.
  void use_avx2(bool on);
  bool uses_avx2() const { return avx2_; }

  // Orders and analyses the block pattern of `lower`, the lower triangle (diagonal included) of
  // a symmetric matrix of D N rows whose non-zeros lie in D x D blocks. The factorisation of
  // any matrix with this scalar pattern may follow. With keep_ordering the particles' order of
  // the last analysis (of as many particles) is kept where the factorisation it gives costs at
  // most kReorderGrowth times what it cost on the pattern it was computed for (AMD orders
  // again otherwise): after a few contacts are made or broken the old order fills in about as
  // little, and AMD costs a sixth to a tenth of a factorisation in 3D N = 512 and a little more
  // than one in 2D N = 1024.
  void analyze(const Eigen::SparseMatrix<double>& lower, bool keep_ordering = false);
  static constexpr double kReorderGrowth = 1.1;
  // AMD orderings computed by analyze().
  long long orderings() const { return orderings_; }
  // The next analyze() orders afresh (what it then does is a function of the pattern alone).
  void forget_ordering() { ordered_flops_ = 0.0; }

  // Factorises a matrix with the analysed pattern. False if a pivot is zero or not finite.
  bool factorize(const Eigen::SparseMatrix<double>& lower);

  // Non-positive scalar pivots of the last factorisation (0: positive definite).
  long long non_positive_pivots() const { return non_positive_; }

  // x = A^-1 b with the last factorisation (x may not alias b).
  void solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const;

  // Work measures (multiply-adds, up to a constant factor): D^3 c^2 summed over the columns of
  // L (c blocks below the diagonal), the scale of the scalar sum of squared column counts; and
  // 2 D^2 block_nonzeros() + D^2 N for one solve.
  double factorisation_flops() const { return factor_flops_; }
  double solve_flops() const { return solve_flops_; }
  // Blocks of L below the diagonal.
  long long block_nonzeros() const { return static_cast<long long>(row_.size()); }

 private:
  void order(const std::vector<int>& block_start, const std::vector<int>& block_row);
  void symbolic(const Eigen::SparseMatrix<double>& lower, const std::vector<int>& block_start,
                const std::vector<int>& block_row);

  int n_ = 0;  // particles
  long long orderings_ = 0;
  double ordered_flops_ = 0.0;     // factorisation_flops() of the pattern old_of_ was made for
  std::vector<int> old_of_;        // old_of_[new] = old particle
  std::vector<int> parent_;        // elimination tree
  std::vector<int> column_start_;  // of L's columns in row_ and value_ (size n_ + 1)
  std::vector<int> row_;           // block rows of L, column by column
  std::vector<Block> value_;       // blocks of L
  // H permuted, by columns above the diagonal: column k's rows upper_row_[upper_start_[k]..]
  // and blocks upper_value_, and diagonal blocks.
  std::vector<int> upper_start_;
  std::vector<int> upper_row_;
  std::vector<Block> upper_value_;
  std::vector<Block> diagonal_in_;
  // Where each scalar non-zero of `lower` goes: block slot (upper blocks, then diagonal blocks
  // from upper_row_.size()), and index within the block, transposed or not, and, on the
  // diagonal, its mirror.
  struct Target {
    int slot;
    int index;
    int mirror;  // index of the mirrored entry in a diagonal block, or -1
  };
  std::vector<Target> target_;
  // D_k = P^T L diag(d) L^T P (diagonal pivoting): applying D_k^-1 through its factors keeps
  // the stiff components of a nearly singular block (a particle held by one contact and the
  // shift), which a product with the explicit inverse (entries ~ 1 / shift) would lose.
  struct Pivot {
    Block l;                    // unit lower triangular
    BlockVector inverse_d;      // 1 / d
    std::array<int, D> gather;  // P y = (y[gather[0]], y[gather[1]], ...)
    // y = D_k^-1 y, column by column.
    template <typename M>
    void apply(M& y) const;
  };
  std::vector<Pivot> pivot_;
  long long non_positive_ = 0;
  double factor_flops_ = 0.0;
  double solve_flops_ = 0.0;
  bool avx2_ = D == 3 && simd::cpu_has_avx2();
  // Factorisation scratch: the blocks of row k being formed, and the solves' vector, by
  // particle, each block column padded to kLanes doubles (4 in 3D, 2 in 2D; what the padding
  // lane holds is never read).
  static constexpr int kLanes = D == 3 ? 4 : 2;
  std::vector<double> y_;
  std::vector<int> flag_;
  std::vector<int> pattern_;
  std::vector<int> filled_;
  mutable std::vector<double> z_;
};

extern template class BlockLdlt<2>;
extern template class BlockLdlt<3>;

}  // namespace sim
