// Solves with a sparse L D L^T factorisation by supernodes.
//
// Eigen's SimplicialLDLT factors P A P^T = L D L^T column by column and solves the same way,
// through its generic sparse triangular views. The factor of a contact Hessian has the block
// structure of the particles: the D coordinates of a particle share their contacts, AMD orders
// them together, and their columns of L form a chain (a supernode): column j's pattern is column
// j + 1 plus row j + 1. One pass over a chain's shared rows updates (forward solve) or reads
// (backward) every entry once for all the chain's columns. Measured on Hessians of jammed
// packings at p~ = 0.05 (sim_bench BM_NewtonAlgebra, parts 3 and 4): 2.1x faster than Eigen's
// solve() for 2D N = 1024, 2.3x for 3D N = 512; preconditioned conjugate gradients spend most
// of their time here.
#pragma once

#include <Eigen/SparseCholesky>
#include <vector>

namespace sim {

using SparseLdlt =
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::AMDOrdering<int>>;

class ChainedLdltSolve {
 public:
  // Chains of at most this many columns: one particle's coordinates in 2D and 3D.
  static constexpr int kMaxChain = 3;

  // Reads the structure and pivots of a successful factorisation; call after every factorize().
  void prepare(const SparseLdlt& factor);

  // x = A^-1 b with the factorisation prepare() read (x may not alias b). The result equals
  // factor.solve(b) up to round-off (the sums are taken in another order).
  void solve(const SparseLdlt& factor, const Eigen::VectorXd& b, Eigen::VectorXd& x);

  // The first column of every chain, then the number of columns.
  const std::vector<int>& chain_start() const { return chain_start_; }

 private:
  std::vector<int> chain_start_;
  Eigen::VectorXd inverse_pivots_;  // D^-1
  Eigen::VectorXd scratch_;         // the permuted right-hand side
};

}  // namespace sim
