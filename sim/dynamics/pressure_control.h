// Relaxation at fixed pressure: relax at fixed box, measure p, rescale all lengths toward the
// target, repeat until the force and pressure criteria hold together.
//
// Rescaling the box and positions by s (diameters fixed) is equivalent for harmonic contacts to
// rescaling every diameter by 1/s (the paper's swelling), and keeps D_s = 1 as the unit.
// The rescale is a Newton step on p(s) with the contact set frozen:
//   p(s) = K / (d V s^(d-1)) sum_c r_c (sigma_c - s r_c),
//   dp/ds|_(s=1) = (1 - d) p - K sum_c r_c^2 / V,
// clamped to a relative change of max_scale_step. With no contact, or only the residual pressure
// an unjammed packing keeps at the force tolerance (a few force_tol p_target), the box is
// compressed by max_scale_step (halved after each such compression overshoots the target), which
// is how preparation finds jamming from a dilute random placement.
#pragma once

#include <functional>
#include <string>

#include "sim/dynamics/damped_verlet.h"
#include "sim/dynamics/fire.h"
#include "sim/dynamics/newton.h"
#include "sim/dynamics/relax_result.h"
#include "sim/dynamics/system.h"
#include "sim/interaction/forces.h"

namespace sim {

enum class RelaxMethod { kFire, kDampedVerlet, kNewton };

struct RelaxSettings {
  RelaxMethod method = RelaxMethod::kFire;
  double force_tol = 1e-6;             // relative to the typical contact force p D_s^(d-1)
  double pressure_tol = 5e-3;          // |p / p_target - 1|
  long long max_iterations = 1000000;  // per relaxation at fixed box
  int max_rescales = 200;
  double max_scale_step = 5e-3;  // largest relative box change per rescale
  FireParams fire;
  double damping = 5.0;  // B = damping sqrt(M p D_s^(d-2))
  double damped_dt = 0.1;
  double large_mass = 1.0;  // M, the mass of a large grain
  NewtonParams newton;      // newton.fire is replaced by `fire`, newton_below by the one below
  // Newton only once the largest force is below newton_below p D_s^(d-1) (FIRE before).
  double newton_below = 1.0;
};

struct PressureRelaxResult {
  bool converged = false;
  int rescales = 0;          // box rescales made
  int relaxations = 0;       // relaxations at fixed box
  long long iterations = 0;  // summed over relaxations
  long long force_evaluations = 0;
  double max_force = 0.0;
  double pressure = 0.0;
  double scale = 1.0;  // product of the rescales applied
  std::string reason = "not run";
};

// Relaxes `system` to mechanical equilibrium at pressure target_pressure (absolute, K / D_s^(d-2)).
// On return system.force holds the final forces, and *sums (if given) the final pair sums.
// newton_workspace (may be null: a fresh one for this call) keeps Newton's factorisation across
// calls; see NewtonWorkspace for what that does to reproducibility.
template <int D>
PressureRelaxResult relax_at_pressure(System<D>& system, double target_pressure,
                                      const RelaxSettings& settings, PairSums<D>* sums,
                                      NewtonWorkspace<D>* newton_workspace = nullptr);

// One relaxation at fixed box with the configured method. newton_workspace (may be null) keeps
// Newton's factorisation between relaxations.
template <int D>
RelaxResult relax_fixed_box(System<D>& system, double target_pressure,
                            const RelaxSettings& settings,
                            NewtonWorkspace<D>* newton_workspace = nullptr);

}  // namespace sim
