#include "sim/observe/describe.h"

#include <algorithm>

#include "sim/geometry/neighbor_list.h"
#include "sim/interaction/forces.h"
#include "sim/observe/contacts.h"
#include "sim/observe/mechanics.h"

namespace sim {

template <int D>
StateDescription<D> describe(const Configuration<D>& c, double stiffness, double min_overlap) {
  const double cutoff = *std::max_element(c.diameter.begin(), c.diameter.end());
  NeighborList<D> list(cutoff, 0.1 * cutoff);
  list.build(c);
  std::vector<Vec<D>> force;
  PairSums<D> sums;
  compute_forces<D, true>(c, list, HarmonicContact(stiffness), force, &sums);
  const Mechanics<D> m = measure_mechanics(c, sums, stiffness);
  StateDescription<D> d;
  d.energy = m.energy;
  d.stress = m.stress;
  d.pressure = m.pressure;
  d.p_tilde = m.p_tilde;
  d.stress_ratio = m.stress_ratio;
  d.packing_fraction = m.packing_fraction;
  for (const auto& f : force) d.max_force = std::max(d.max_force, f.norm());
  d.touching = sums.touching;
  const ContactStats s = contact_statistics(
      c.size(), D, contact_keys(c, list, min_overlap * std::max(m.p_tilde, 0.0)));
  d.contacts = s.contacts;
  d.rattlers = s.rattlers;
  d.contact_number = s.contact_number;
  d.isostatic_contact_number = s.isostatic_contact_number;
  return d;
}

template StateDescription<2> describe<2>(const Configuration<2>&, double, double);
template StateDescription<3> describe<3>(const Configuration<3>&, double, double);

}  // namespace sim
