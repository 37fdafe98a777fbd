// ContactHessian: the sparse Hessian of the harmonic contact energy, for Newton relaxation.
//
//   U = (K/2) sum_c (sigma_c - r_c)^2 over touching pairs c = (i, j), d = x_i - x_j, r = |d|,
//   n = d / r. Per contact, with delta = sigma - r (the overlap),
//     k_c = d^2 U_c / dd dd^T = K n n^T - K (delta / r) (I - n n^T),
//   and H_ii += k_c, H_jj += k_c, H_ij = H_ji -= k_c (the second term, the stress term, is
//   negative: a compressed contact softens the transverse direction).
//
// What it is for: assembling H + shift I (D N square, the lower triangle of a column-major
// Eigen::SparseMatrix) at the current positions, with a sparsity pattern that is kept while the
// set of touching pairs does not change, so that a sparse factorisation can keep its symbolic
// analysis. What it does not do: solve, or decide anything about the relaxation.
//
// Rattlers (with `stabilize_rattlers`): particles left with fewer than D + 1 touching pairs after
// iterative removal carry no load; a transient overlap of such a particle makes its stress term
// a negative eigenvalue of H that is not an instability of the packing. For every contact with a
// rattler the stress term is dropped (k_c = K n n^T, positive semi-definite), so that a negative
// pivot of the factorisation means an unstable contact network. Contacts among the remaining
// (backbone) particles keep the exact Hessian.
//
// Self-pairs (a particle touching its own image in a tiny box) contribute nothing: their four
// blocks cancel. Several images of one pair add into the same blocks.
#pragma once

#include <Eigen/SparseCore>
#include <cstdint>
#include <utility>
#include <vector>

#include "sim/dynamics/simd_pair.h"
#include "sim/geometry/configuration.h"
#include "sim/geometry/neighbor_list.h"
#include "sim/geometry/vec.h"

namespace sim {

template <int D>
class ContactHessian {
 public:
  using Matrix = Eigen::SparseMatrix<double>;  // column-major, int indices

  // Assembles the lower triangle of H + shift I at the current positions (stiffness K, shift in
  // K). Returns true if the sparsity pattern changed since the previous call (or on the first).
  bool assemble(const Configuration<D>& c, const NeighborList<D>& list, double stiffness,
                double shift, bool stabilize_rattlers);

  // Lower triangle of H + shift I, D N square; dof a of particle i is row D i + a. Its values
  // are filled from the pairs' blocks on the first call after assemble() (only Newton's
  // factorisations need them, the products use the blocks).
  const Matrix& lower() const {
    if (!lower_filled_) fill_lower();
    return matrix_;
  }

  // y = (H + shift I) x from the pairs' blocks, y_p += k (x_p - x_q), y_q -= k (x_p - x_q) over
  // the keys in order after y = shift x; in 3D by SSE2 or AVX2 with the same bits (each element
  // by the same operations in the same order, as in BlockLdlt), in 2D by SSE2. lower() is not
  // needed for it.
  void multiply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const;
  // The kernel: AVX2 if `on` and the processor has it (the default), else SSE2 (for tests).
  // Always off in 2D.
  void use_avx2(bool on);
  bool uses_avx2() const { return avx2_; }

  // Particles counted as rattlers by the last assemble (0 without stabilize_rattlers).
  int rattlers() const { return rattlers_; }
  // Per particle, 1 for a rattler of the last assemble.
  const std::vector<char>& rattler_flags() const { return rattler_; }
  // Touching pairs (with images, without self-pairs) seen by the last assemble.
  std::size_t contacts() const { return contacts_.size(); }
  // The touching pairs (p, q), p < q, of the last assemble, sorted and unique (the images of a
  // pair are one key), and for each the D x D block k it added to H (summed over its images;
  // H_pp += k, H_qq += k, H_qp -= k).
  using Key = std::pair<std::uint32_t, std::uint32_t>;
  const std::vector<Key>& keys() const { return keys_; }
  const std::vector<Mat<D>>& key_blocks() const { return blocks_; }

 private:
  struct Contact {
    std::uint32_t p;  // smaller index
    std::uint32_t q;  // larger index
    Vec<D> d;
    double r;
    double sigma;
  };

  void build_pattern(int n);
  void find_rattlers(int n);
  void fill_lower() const;

  std::vector<Contact> contacts_;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> keys_;  // sorted unique (p, q)
  std::vector<Mat<D>> blocks_;                                 // per key
  std::vector<Mat<D>> contact_blocks_;  // per contact, in contacts_' order: the block it adds
  std::vector<int> contact_keys_;       // per contact, its key's index
  std::vector<std::pair<std::uint32_t, std::uint32_t>> new_keys_;  // scratch
  std::vector<int> first_;     // keys_ of particle p: [first_[p], first_[p + 1])
  std::vector<char> rattler_;  // per particle
  std::vector<int> degree_;
  std::vector<int> adjacency_start_;
  std::vector<std::uint32_t> adjacency_;
  std::vector<std::uint32_t> queue_;
  int rattlers_ = 0;
  int size_ = -1;
  double shift_ = 0.0;
  mutable Matrix matrix_;  // values filled by lower() when first asked after assemble()
  mutable bool lower_filled_ = false;
  // 3D: each key's block by columns of 4 (the last value of each 0), and multiply()'s vectors
  // x and y by particles of 4, in one buffer (see multiply()).
  std::vector<double> padded_;
  mutable std::vector<double> xy4_;
  bool avx2_ = D == 3 && simd::cpu_has_avx2();
};

extern template class ContactHessian<2>;
extern template class ContactHessian<3>;

}  // namespace sim
