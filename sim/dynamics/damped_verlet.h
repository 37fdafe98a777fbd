// Damped velocity Verlet: the paper's relaxation (Thompson & Clark 2019, Methods).
//
//   m_i dv_i/dt = F_i - B v_i,   B = damping * sqrt(M p D_s^(d-2)),
//
// M the large-grain mass and p the target pressure (the paper's B = 5 sqrt(M p)). Velocity
// Verlet with the drag split symmetrically:
//   v(t+dt/2) = v(t) + dt/2 (F(t) - B v(t)) / m
//   x(t+dt)   = x(t) + dt v(t+dt/2)
//   v(t+dt)   = (v(t+dt/2) + dt/2 F(t+dt) / m) / (1 + dt B / (2 m)).
// Same stopping rule as FIRE: largest net force below force_tol.
#pragma once

#include "sim/dynamics/relax_result.h"
#include "sim/dynamics/system.h"

namespace sim {

struct DampedVerletParams {
  double dt = 0.1;
  double damping_coefficient = 1.0;  // B itself (mass / time), computed by the caller
};

template <int D>
RelaxResult damped_verlet_relax(System<D>& system, const DampedVerletParams& params,
                                double force_tol, long long max_iterations);

}  // namespace sim
