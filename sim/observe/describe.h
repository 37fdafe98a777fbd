// describe(): every observable of one static configuration, as `yieldscale inspect` prints it.
// A pure function of the configuration (no relaxation); contacts are counted with the same
// threshold rule as during a run (min_overlap relative to the state's own p~).
#pragma once

#include "sim/geometry/configuration.h"
#include "sim/geometry/vec.h"

namespace sim {

template <int D>
struct StateDescription {
  double energy = 0.0;
  Mat<D> stress = Mat<D>::Zero();
  double pressure = 0.0;
  double p_tilde = 0.0;
  double stress_ratio = 0.0;
  double packing_fraction = 0.0;
  double max_force = 0.0;
  long long touching = 0;  // pairs with r < sigma_ij
  long long contacts = 0;  // among non-rattlers, above the overlap threshold
  long long rattlers = 0;
  double contact_number = 0.0;
  double isostatic_contact_number = 0.0;
};

template <int D>
StateDescription<D> describe(const Configuration<D>& c, double stiffness, double min_overlap);

extern template StateDescription<2> describe<2>(const Configuration<2>&, double, double);
extern template StateDescription<3> describe<3>(const Configuration<3>&, double, double);

}  // namespace sim
