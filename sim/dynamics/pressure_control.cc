#include "sim/dynamics/pressure_control.h"

#include <algorithm>
#include <cmath>
#include <optional>

namespace sim {

namespace {

// A relaxation stops once every net force is below force_tol p_target, so an unjammed packing
// keeps overlaps of about that force / K and a pressure of about force_tol p_target (measured: up
// to 2.2 times it, 2D and 3D, from phi = 0.5 to just below jamming). Pressures below this many
// times force_tol p_target are residual, not carried by a rigid contact network.
constexpr double kResidualPressureFactor = 10.0;

}  // namespace

template <int D>
RelaxResult relax_fixed_box(System<D>& system, double target_pressure,
                            const RelaxSettings& settings, NewtonWorkspace<D>* newton_workspace) {
  // Typical contact force p D_s^(d-1), with D_s = 1.
  const double force_tol = settings.force_tol * target_pressure;
  if (settings.method == RelaxMethod::kFire) {
    return fire_relax(system, settings.fire, force_tol, settings.max_iterations);
  }
  if (settings.method == RelaxMethod::kNewton) {
    NewtonParams newton = settings.newton;
    newton.fire = settings.fire;
    newton.newton_below = settings.newton_below * target_pressure;
    return newton_relax(system, newton, force_tol, settings.max_iterations, newton_workspace);
  }
  DampedVerletParams dv;
  dv.dt = settings.damped_dt;
  dv.damping_coefficient = settings.damping * std::sqrt(settings.large_mass * target_pressure);
  return damped_verlet_relax(system, dv, force_tol, settings.max_iterations);
}

template <int D>
PressureRelaxResult relax_at_pressure(System<D>& system, double target_pressure,
                                      const RelaxSettings& settings, PairSums<D>* sums_out,
                                      NewtonWorkspace<D>* newton_workspace) {
  PressureRelaxResult out;
  const long long evals_before = system.force_evaluations;
  const double residual_pressure = kResidualPressureFactor * settings.force_tol * target_pressure;
  // Compression per rescale while the packing carries no pressure; halved whenever it overshot the
  // target, so that compress, decompress (Newton), unjam, compress cannot cycle.
  double free_step = settings.max_scale_step;
  bool after_free_step = false;
  PairSums<D> sums;
  // Newton's factorisation is kept between the relaxations of this call, and beyond it in the
  // caller's workspace if one is given.
  std::optional<NewtonWorkspace<D>> local_workspace;
  if (newton_workspace == nullptr && settings.method == RelaxMethod::kNewton) {
    newton_workspace = &local_workspace.emplace();
  }
  for (;;) {
    const RelaxResult r = relax_fixed_box(system, target_pressure, settings, newton_workspace);
    ++out.relaxations;
    out.iterations += r.iterations;
    out.max_force = r.max_force;
    sums = system.evaluate_sums();
    const double volume = system.config.box.volume();
    const double p = sums.virial.trace() / (D * volume);
    out.pressure = p;
    if (!r.converged) {
      out.reason = "relaxation failed: " + r.reason;
      break;
    }
    if (std::abs(p / target_pressure - 1.0) < settings.pressure_tol) {
      out.converged = true;
      out.reason = "force and pressure within tolerance";
      break;
    }
    if (out.rescales >= settings.max_rescales) {
      out.reason = "pressure rescale limit reached";
      break;
    }
    double s;
    // At a residual pressure the Newton step would treat the touching pairs as a rigid network and
    // compress by only ~ p_target / K per rescale: preparation at low p~ ran out of rescales.
    if (sums.touching == 0 || !(p > residual_pressure)) {
      s = 1.0 - free_step;
      after_free_step = true;
    } else {
      if (after_free_step && p > target_pressure) free_step *= 0.5;
      after_free_step = false;
      const double slope =
          (1.0 - D) * p - system.contact.stiffness() * sums.r2_sum / volume;  // dp/ds < 0
      s = 1.0 + (target_pressure - p) / slope;
      s = std::clamp(s, 1.0 - settings.max_scale_step, 1.0 + settings.max_scale_step);
    }
    system.config.scale(s);
    system.note_moved(0.0);
    out.scale *= s;
    ++out.rescales;
  }
  out.force_evaluations = system.force_evaluations - evals_before;
  if (sums_out) *sums_out = sums;
  return out;
}

template RelaxResult relax_fixed_box<2>(System<2>&, double, const RelaxSettings&,
                                        NewtonWorkspace<2>*);
template RelaxResult relax_fixed_box<3>(System<3>&, double, const RelaxSettings&,
                                        NewtonWorkspace<3>*);
template PressureRelaxResult relax_at_pressure<2>(System<2>&, double, const RelaxSettings&,
                                                  PairSums<2>*, NewtonWorkspace<2>*);
template PressureRelaxResult relax_at_pressure<3>(System<3>&, double, const RelaxSettings&,
                                                  PairSums<3>*, NewtonWorkspace<3>*);

}  // namespace sim
