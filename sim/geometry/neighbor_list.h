// NeighborList: every pair of particles (and of images) closer than its contact distance plus
// the skin, sigma_ij + skin with sigma_ij = (D_i + D_j) / 2 (or plus a nearer skin: "Two
// reaches" below), kept valid under motion, affine simple shear and uniform box scaling. (One
// radius of cutoff + skin for every pair, cutoff the largest contact distance, lists 1.10x the
// pairs of a jammed bidisperse 1:1.4 packing in 2D (N = 1024, p~ = 1e-3) and 1.22x in 3D (N = 512),
// pairs that the force loop visits and skips: an evaluation took 1.04x and 1.11x as long
// (docs/benchmarks.md). The pairs that touch, and so every force and its summation order, are the
// same.)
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
//
// Two reaches: a build finds the pairs within sigma_ij + skin, but the list holds only those of
// them within sigma_ij + near_skin (near_skin <= skin), refreshed from the built ones, a pass
// over them, whenever the bound above, with near_skin for skin since the last refresh, falls
// below sigma_ij. The built pairs serve while every pair they do not hold is still at least
// sigma_ij + near_skin apart (the bound above, from the build, with sigma_ij + near_skin for
// sigma_ij); otherwise the refresh is a build. So the force loop visits fewer pairs that do
// not touch, and a cell-list build is needed about as rarely as with one reach. Refreshed or
// built, the list holds the touching pairs in the same order, so the forces are the same bits.
// (With the simulator's near skin, kNearSkin: see there.)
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
  // configurations built from); skin > 0, the reach of a build beyond the contact distance;
  // near_skin in (0, skin], that of the pairs listed (see "Two reaches" above).
  NeighborList(double cutoff, double skin, double near_skin);
  NeighborList(double cutoff, double skin) : NeighborList(cutoff, skin, skin) {}

  // The near skin of the simulator's lists (System), where the skin is larger. Over 50 strain
  // steps of 3D N = 512 at p~ = 1e-3 (the comparison's first packing, skin 0.3) the force loop
  // visits 0.71x the pairs (0.78x with 0.1, 0.67x with 0.03), at the cost of 82 refreshes, two
  // more builds and 378 exact displacement bounds (O(N) each); 2D N = 1024 at 1e-3 0.83x, 3D at
  // p~ = 0.05 0.80x over 300 steps but 51 builds against 42 (docs/benchmarks.md).
  static constexpr double kNearSkin = 0.05;

  // Rebuilds the list at the current positions (which need not be wrapped).
  void build(const Configuration<D>& c);

  // To be called after every non-affine move of the positions, with max_step >= the largest
  // distance any particle moved in it (0 after affine steps or box scaling only). Refreshes the
  // listed pairs, or rebuilds, when the list could miss a pair. Returns true if it did.
  bool update(const Configuration<D>& c, double max_step);

  const std::vector<std::pair<std::uint32_t, std::uint32_t>>& interior() const { return interior_; }
  const std::vector<ImagePair>& boundary() const { return boundary_; }

  double cutoff() const { return cutoff_; }
  double skin() const { return skin_; }
  double near_skin() const { return near_skin_; }
  double radius() const { return cutoff_ + skin_; }  // the largest pair's reach in a build
  long long builds() const { return builds_; }
  long long refreshes() const { return refreshes_; }  // by update(), not by a build
  bool uses_cells() const { return uses_cells_; }

 private:
  // Positions, strain and L_x when a set of pairs was found.
  struct Reference {
    std::vector<Vec<D>> position;
    double strain = 0.0;
    double length_x = 1.0;
  };
  void build_cells(const Configuration<D>& c);
  void build_all_pairs(const Configuration<D>& c);
  void add_pair(std::uint32_t i, std::uint32_t j, const std::array<int, D>& n);
  void sort_pairs(int n);
  // The listed pairs: those of the built ones within sigma_ij + near_skin.
  void refresh(const Configuration<D>& c);
  // (u_(1) + u_(2)) / 2, the mean of the two largest non-affine displacements since `from`.
  double nonaffine_bound(const Configuration<D>& c, const Reference& from) const;
  // How large that mean may grow, since pairs within sigma_ij + reach were found at `from`, for
  // every pair not found to stay at least sigma_ij + margin apart.
  double allowed_bound(const Configuration<D>& c, const Reference& from, double reach,
                       double margin) const;

  double cutoff_;
  double skin_;
  double near_skin_;
  bool uses_cells_ = false;
  long long builds_ = 0;
  long long refreshes_ = 0;

  // Found by the last build (within sigma_ij + skin), and listed (within sigma_ij + near_skin
  // at the last refresh).
  std::vector<std::pair<std::uint32_t, std::uint32_t>> built_interior_;
  std::vector<ImagePair> built_boundary_;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> interior_;
  std::vector<ImagePair> boundary_;

  Reference built_;
  Reference listed_;
  double smallest_ = 0.0;  // the smallest contact distance (diameter) at the last build
  // An upper bound of nonaffine_bound(c, listed_): each move of at most max_step raises either
  // of the two largest |u| by at most max_step, and so their mean.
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
