// System: what the relaxers act on. A configuration, its masses, the neighbor list that
// follows it, the contact law, and the force buffer, plus counters of the work done.
//
// Units: lengths D_s, stiffness K, masses proportional to D^d with the small-grain mass m_s;
// time sqrt(m_s / K).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "sim/geometry/configuration.h"
#include "sim/geometry/neighbor_list.h"
#include "sim/interaction/forces.h"
#include "sim/interaction/harmonic_contact.h"

namespace sim {

template <int D>
struct System {
  System(Configuration<D> configuration, std::vector<double> masses, double stiffness, double skin)
      : config(std::move(configuration)),
        mass(std::move(masses)),
        contact(stiffness),
        list(*std::max_element(config.diameter.begin(), config.diameter.end()), skin,
             std::min(skin, NeighborList<D>::kNearSkin)) {
    inverse_mass.resize(mass.size());
    for (std::size_t i = 0; i < mass.size(); ++i) inverse_mass[i] = 1.0 / mass[i];
    list.build(config);
  }

  Configuration<D> config;
  std::vector<double> mass;
  std::vector<double> inverse_mass;
  HarmonicContact contact;
  NeighborList<D> list;
  std::vector<Vec<D>> force;
  long long force_evaluations = 0;
  // The touching pairs' signature (touching_pair_signature) at the last evaluate_energy that
  // asked for it.
  std::uint64_t touching_signature = 0;

  // Forces only; returns the largest |F_i|.
  double evaluate_forces() {
    compute_forces<D, false>(config, list, contact, force);
    ++force_evaluations;
    return max_force();
  }

  // Forces and energy, and with_signature also touching_signature; returns the energy.
  double evaluate_energy(bool with_signature = false) {
    const double energy = compute_forces_energy<D>(config, list, contact, force,
                                                   with_signature ? &touching_signature : nullptr);
    ++force_evaluations;
    return energy;
  }

  // Forces plus energy, virial and the pressure-control sums.
  PairSums<D> evaluate_sums() {
    PairSums<D> sums;
    compute_forces<D, true>(config, list, contact, force, &sums);
    ++force_evaluations;
    return sums;
  }

  double max_force() const {
    double m2 = 0.0;
    for (const auto& f : force) m2 = std::max(m2, f.squaredNorm());
    return std::sqrt(m2);
  }

  // Moves particles by dx[i] and tells the neighbor list; max_step bounds |dx[i]|.
  void note_moved(double max_step) { list.update(config, max_step); }
};

// Masses proportional to D^d, the small grain (D = 1) having mass `density`.
template <int D>
std::vector<double> grain_masses(const std::vector<double>& diameter, double density) {
  std::vector<double> m(diameter.size());
  for (std::size_t i = 0; i < m.size(); ++i) m[i] = density * std::pow(diameter[i], D);
  return m;
}

}  // namespace sim
