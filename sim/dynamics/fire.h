// FIRE 2.0 energy minimisation at fixed box.
//
// Bitzek et al., PRL 97, 170201 (2006); the 2.0 variant of Guenole et al., Comput. Mater. Sci.
// 175, 109584 (2020): semi-implicit Euler, velocity mixing after the velocity update,
// v <- (1 - alpha) v + alpha |v| F/|F|, a half step back and a velocity reset on an uphill step
// (P = F.v <= 0), and an initial delay during which dt is not cut.
//
// NOTE: the mixing uses mass-weighted velocities and forces over the whole system (one global
// alpha), as the paper's algorithm; masses are the grains' (D^d), so the path differs from a
// unit-mass FIRE, not the minimum it finds.
//
// Stops when the largest net force is below force_tol (absolute, K D_s), after max_iterations,
// or after max_uphill consecutive uphill steps; the result says which.
#pragma once

#include "sim/dynamics/relax_result.h"
#include "sim/dynamics/system.h"

namespace sim {

struct FireParams {
  double dt = 0.05;
  double dt_max = 0.5;
  double dt_min = 1e-3;
  int n_delay = 5;
  double f_inc = 1.1;
  double f_dec = 0.5;
  double alpha_start = 0.25;
  double f_alpha = 0.99;
  long long max_uphill = 2000;
};

template <int D>
RelaxResult fire_relax(System<D>& system, const FireParams& params, double force_tol,
                       long long max_iterations);

}  // namespace sim
