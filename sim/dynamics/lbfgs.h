// L-BFGS energy minimisation at fixed box: Newton's way through plastic events.
//
// Nocedal & Wright, Numerical Optimization (2006), algorithms 7.4 and 7.5: the direction from the
// last `memory` steps s_k and gradient changes y_k (two-loop recursion, initial inverse Hessian
// gamma I with gamma = s.y / y.y of the last pair), a step capped so that no particle moves more
// than max_step, and a backtracking line search on the energy (Armijo; where the energy change
// is within round-off of the energy, on its trapezoidal estimate alpha (g0 + g).d / 2 from the
// slopes at both ends). A pair with s.y <= 0 (negative curvature along the step, as inside an
// instability) is not stored. Where the direction is not a descent direction, or its line
// search fails, the memory is dropped and the step is steepest descent.
//
// What it is for: crossing an instability, where the Hessian is not positive definite and
// Newton does not apply. There (2D N = 1024 and 3D N = 512 at p~ = 1e-3, the matched tolerance
// of the LAMMPS comparison) whole Newton runs with it take 0.61x the force evaluations they took
// with FIRE fallbacks, each evaluation with the energy (compute_forces_energy: no virial); its
// vector work per iteration costs 0.9 of an evaluation in 2D and half of one in 3D, so the runs
// take 0.88x the CPU time (docs/benchmarks.md).
//
// Stops when the largest net force is below force_tol (absolute, K D_s), after max_iterations,
// when a line search fails even along steepest descent, or after max_stalled iterations
// without progress (a new lowest largest force, or an energy fallen by more than 1e-9 of it);
// the result says which. On a failed line search the positions are those of the last accepted
// step (up to round-off) and the forces are evaluated there.
#pragma once

#include <cstddef>
#include <vector>

#include "sim/dynamics/relax_result.h"
#include "sim/dynamics/system.h"

namespace sim {

struct LbfgsParams {
  int memory = 4;              // NOTE: measured against 2, 3, 6 and 8: see lbfgs.cc
  double max_step = 0.1;       // largest displacement of a particle per iteration, D_s
  double initial_gamma = 0.1;  // first step -gamma F / K: below 1 / (largest eigenvalue of H)
  int max_backtracks = 20;     // halvings of the step in a line search
  long long max_stalled = 1000;
};

// Scratch kept between relaxations (allocations only: every relaxation starts without memory).
struct LbfgsWorkspace {
  std::vector<double> s;  // steps, memory + 1 columns of D N (a ring with one spare column)
  std::vector<double> y;  // gradient changes, the same
  std::vector<double> rho;
  std::vector<double> a;
  std::vector<double> g;  // gradient (-F) at the current positions
  std::vector<double> d;  // direction
};

// d = -H g, H the L-BFGS inverse Hessian of the pairs (s_j, y_j, rho_j = 1 / s_j.y_j) stored in
// columns of dofs values: `stored` of them in a ring of `slots` columns, the newest in column
// `newest` and the older ones before it (cyclically), over the initial gamma I; a is scratch
// (slots values). The two-loop recursion (Nocedal & Wright, algorithm 7.4); exposed for its test.
void lbfgs_direction(const double* s, const double* y, const double* rho, double* a, int slots,
                     int stored, int newest, double gamma, const double* g, double* d,
                     std::size_t dofs);

template <int D>
RelaxResult lbfgs_relax(System<D>& system, const LbfgsParams& params, double force_tol,
                        long long max_iterations, LbfgsWorkspace& ws);

}  // namespace sim
