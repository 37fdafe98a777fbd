// The neighbor loop, written once: visits every touching pair (r < sigma_ij) of a
// NeighborList with its separation d = x_i - x_j (minimum image through the list's image shift).
//
// Every force, energy, stress and contact computation is a small visitor passed to
// for_each_touching_pair; the loop itself has no physics.
#pragma once

#include "sim/geometry/configuration.h"
#include "sim/geometry/neighbor_list.h"

namespace sim {

// visit(i, j, d, r2, sigma) for every listed pair with |d|^2 < sigma^2.
template <int D, typename Visitor>
inline void for_each_touching_pair(const Configuration<D>& c, const NeighborList<D>& list,
                                   Visitor&& visit) {
  const Vec<D>* x = c.position.data();
  const double* diameter = c.diameter.data();
  for (const auto& [i, j] : list.interior()) {
    const Vec<D> d = x[i] - x[j];
    const double r2 = d.squaredNorm();
    const double sigma = 0.5 * (diameter[i] + diameter[j]);
    if (r2 < sigma * sigma) visit(i, j, d, r2, sigma);
  }
  for (const auto& p : list.boundary()) {
    const Vec<D> d = x[p.i] - x[p.j] - c.box.image_shift(p.image);
    const double r2 = d.squaredNorm();
    const double sigma = 0.5 * (diameter[p.i] + diameter[p.j]);
    if (r2 < sigma * sigma) visit(p.i, p.j, d, r2, sigma);
  }
}

}  // namespace sim
