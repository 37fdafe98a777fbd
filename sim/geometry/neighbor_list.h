// NeighborList: every pair of particles (and of images) closer than its contact distance plus
// the skin, sigma_ij + skin with sigma_ij = (D_i + D_j) / 2, kept valid under motion, affine
// simple shear and uniform box scaling. (One radius of cutoff + skin for every pair, cutoff the
// largest contact distance, lists 1.10x the pairs of a jammed bidisperse 1:1.4 packing in 2D
// (N = 1024, p~ = 1e-3) and 1.22x in 3D (N = 512), pairs that the force loop visits and skips:
// an evaluation took 1.04x and 1.11x as long (docs/benchmarks.md). The pairs that touch, and so
// every force and its summation order, are the same.)
//
// What it is for: the force loop visits list pairs only. What it does not do: physics; it
// does not know which pairs actually touch.
//
// Pairs are stored half (i < j, each pair once). A pair whose minimum image is in the primary
// cell goes to `interior()` as (i, j); a pair across a face goes to `boundary()` with the integer
// image n, so that the separation is d = x_i - x_j - box.image_shift(n). Image shifts use the
// unwrapped Lees-Edwards offset, so they stay continuous while the strain grows between
// rebuilds.
//
// Determinism: pairs are kept sorted by (i, j, image) whatever the build method and whenever
// the list was built, and positions are never changed by the list (cells are found from
// wrapped copies). Every pair that touches is in any valid list, so the forces summed in list
// order are the same bits whenever the list was last rebuilt: a run resumed from a checkpoint
// (which rebuilds) continues bit-for-bit.
//
// Construction: a cell list when every box length holds at least three cells of width >=
// cutoff + skin (each particle searches half the neighbouring cells, so each pair is found
// once, at any offset); otherwise, in small boxes, all pairs against every image within reach,
// which also finds several images of one pair (and of a particle with itself) when the box is
// smaller than twice the list radius.
//
// Validity: after the list is built at reference positions x0, the current positions are
// x = A x0 + u, where A is the affine map of the box since the build (shear by the strain change,
// isotropic scale s) and u the non-affine displacement. A pair not listed at the build, at least
// sigma_ij + skin apart, is then at least sigma_min(A) (sigma_ij + skin) - |u_i| - |u_j| apart,
// sigma_min(A) the smallest singular value of A, and |u_i| + |u_j| is at most u_(1) + u_(2), the
// two largest |u|. The list is rebuilt when that bound falls below sigma_ij for the smallest or
// the largest contact distance (the bound is linear in sigma_ij). Callers report an upper bound
// of each non-affine move (update()); the exact two largest |u| are computed only when the
// running bound gets close. (Through the plastic events of 3D N = 512 at p~ = 0.05 one particle
// often moves further than the rest: 2 u_(1) instead would rebuild 47 times in 300 strain steps
// of the comparison's packing, against 42.)
#pragma once

#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "sim/geometry/configuration.h"

namespace sim {

template <int D>
class NeighborList {
 public:
  struct ImagePair {
    std::uint32_t i;
    std::uint32_t j;
    std::array<int, D> image;
  };

  // cutoff: the largest contact distance (the large-large one, the largest diameter of the
  // configurations built from); skin > 0.
  NeighborList(double cutoff, double skin);

  // Rebuilds the list at the current positions (which need not be wrapped).
  void build(const Configuration<D>& c);

  // To be called after every non-affine move of the positions, with max_step >= the largest
  // distance any particle moved in it (0 after affine steps or box scaling only). Rebuilds
  // when the list could miss a pair. Returns true if it rebuilt.
  bool update(const Configuration<D>& c, double max_step);

  const std::vector<std::pair<std::uint32_t, std::uint32_t>>& interior() const { return interior_; }
  const std::vector<ImagePair>& boundary() const { return boundary_; }

  double cutoff() const { return cutoff_; }
  double radius() const { return cutoff_ + skin_; }  // the largest pair's list radius
  long long builds() const { return builds_; }
  bool uses_cells() const { return uses_cells_; }

 private:
  void build_cells(const Configuration<D>& c);
  void build_all_pairs(const Configuration<D>& c);
  void add_pair(std::uint32_t i, std::uint32_t j, const std::array<int, D>& n);
  void sort_pairs(int n);
  // (u_(1) + u_(2)) / 2, the mean of the two largest non-affine displacements since the build.
  double nonaffine_bound(const Configuration<D>& c) const;
  double allowed_displacement(const Configuration<D>& c) const;

  double cutoff_;
  double skin_;
  bool uses_cells_ = false;
  long long builds_ = 0;

  std::vector<std::pair<std::uint32_t, std::uint32_t>> interior_;
  std::vector<ImagePair> boundary_;

  // State at the last build.
  std::vector<Vec<D>> reference_;
  double reference_strain_ = 0.0;
  double reference_length_x_ = 1.0;
  double smallest_ = 0.0;  // the smallest contact distance (diameter) at the last build
  // An upper bound of nonaffine_bound(): each move of at most max_step raises either of the
  // two largest |u| by at most max_step, and so their mean.
  double motion_bound_ = 0.0;

  // Cell-list scratch, kept to avoid reallocation.
  std::vector<int> cell_of_;
  std::vector<int> cell_start_;
  std::vector<int> cell_particles_;
  std::vector<Vec<D>> wrapped_;
  std::vector<Vec<D>> in_cells_;  // wrapped_ in the order of cell_particles_
  std::vector<std::pair<std::uint32_t, std::uint32_t>> interior_scratch_;  // for sort_pairs()
  std::vector<ImagePair> boundary_scratch_;
  std::vector<int> sort_start_;
};

extern template class NeighborList<2>;
extern template class NeighborList<3>;

}  // namespace sim
