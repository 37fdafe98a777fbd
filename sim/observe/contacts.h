// Contacts of a state: which pairs touch, rattlers, contact number and the isostatic count.
//
// A pair is a contact when its overlap sigma_ij - r exceeds min_overlap * sigma_ij (callers set
// min_overlap relative to p~, so residual overlaps of an imperfectly relaxed state, about
// force_tol p~, do not count; NUMERICS.md "Contacts").
// Rattlers are removed iteratively: a particle with fewer than d + 1 contacts is a rattler, its
// contacts are removed, and the count repeats until no new rattler appears.
//   Z = 2 N_c / (N - N_r),  Z_iso = 2 (d (N - N_r) - d + 1) / (N - N_r)
// (both 0 when every particle is a rattler).
#pragma once

#include <cstdint>
#include <vector>

#include "sim/geometry/neighbor_list.h"

namespace sim {

struct ContactStats {
  long long contacts = 0;  // among non-rattlers
  long long rattlers = 0;
  double contact_number = 0.0;
  double isostatic_contact_number = 0.0;
};

// Sorted keys i * N + j (i < j) of the contacts of c. A pair touching through two images counts
// once per image but has one key; such tiny boxes are rare and documented.
template <int D>
std::vector<std::uint64_t> contact_keys(const Configuration<D>& c, const NeighborList<D>& list,
                                        double min_overlap);

ContactStats contact_statistics(int n_particles, int dimension,
                                const std::vector<std::uint64_t>& keys);

struct ContactChanges {
  long long made = 0;
  long long broken = 0;
};

// Both inputs sorted.
ContactChanges contact_changes(const std::vector<std::uint64_t>& before,
                               const std::vector<std::uint64_t>& after);

extern template std::vector<std::uint64_t> contact_keys<2>(const Configuration<2>&,
                                                           const NeighborList<2>&, double);
extern template std::vector<std::uint64_t> contact_keys<3>(const Configuration<3>&,
                                                           const NeighborList<3>&, double);

}  // namespace sim
