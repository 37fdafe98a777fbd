// Mechanics of a state: stress tensor, pressure, p~, stress ratio, energy, packing fraction.
// Pure functions of the pair sums and the configuration.
//
//   sigma_ab = (1/V) sum_pairs d_a F_b   (each pair once, positive under compression)
//   p = tr(sigma) / d,  p~ = p D_s^(d-2) / K (= p / K, lengths in D_s),  mu = -sigma_xy / p.
#pragma once

#include "sim/geometry/configuration.h"
#include "sim/interaction/forces.h"

namespace sim {

template <int D>
struct Mechanics {
  Mat<D> stress = Mat<D>::Zero();
  double pressure = 0.0;
  double p_tilde = 0.0;
  double stress_ratio = 0.0;
  double energy = 0.0;
  double packing_fraction = 0.0;
  long long touching = 0;
};

template <int D>
Mechanics<D> measure_mechanics(const Configuration<D>& c, const PairSums<D>& sums,
                               double stiffness) {
  Mechanics<D> m;
  const double volume = c.box.volume();
  m.stress = sums.virial / volume;
  m.pressure = m.stress.trace() / D;
  m.p_tilde = m.pressure / stiffness;
  m.stress_ratio = m.pressure > 0.0 ? -m.stress(0, 1) / m.pressure : 0.0;
  m.energy = sums.energy;
  m.packing_fraction = packing_fraction(c);
  m.touching = sums.touching;
  return m;
}

}  // namespace sim
