#include "sim/dynamics/damped_verlet.h"

#include <algorithm>
#include <cmath>

namespace sim {

template <int D>
RelaxResult damped_verlet_relax(System<D>& system, const DampedVerletParams& params,
                                double force_tol, long long max_iterations) {
  const long long evals_before = system.force_evaluations;
  auto& x = system.config.position;
  const auto& inv_m = system.inverse_mass;
  const std::size_t n = x.size();
  const double dt = params.dt;
  const double b = params.damping_coefficient;
  std::vector<Vec<D>> v(n, Vec<D>::Zero());

  double fmax = system.evaluate_forces();
  long long it = 0;
  auto finish = [&](bool converged, const char* reason) {
    return relax_result(converged, it, fmax, system.force_evaluations - evals_before, reason);
  };
  if (fmax < force_tol) return finish(true, "force below tolerance");
  const auto& f = system.force;
  for (it = 1; it <= max_iterations; ++it) {
    double vmax2 = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      v[i] += 0.5 * dt * inv_m[i] * (f[i] - b * v[i]);
      x[i] += dt * v[i];
      vmax2 = std::max(vmax2, v[i].squaredNorm());
    }
    system.note_moved(dt * std::sqrt(vmax2));
    fmax = system.evaluate_forces();
    if (!std::isfinite(fmax)) return finish(false, "non-finite force");
    for (std::size_t i = 0; i < n; ++i) {
      v[i] = (v[i] + 0.5 * dt * inv_m[i] * f[i]) / (1.0 + 0.5 * dt * b * inv_m[i]);
    }
    if (fmax < force_tol) return finish(true, "force below tolerance");
  }
  it = max_iterations;
  return finish(false, "iteration limit reached");
}

template RelaxResult damped_verlet_relax<2>(System<2>&, const DampedVerletParams&, double,
                                            long long);
template RelaxResult damped_verlet_relax<3>(System<3>&, const DampedVerletParams&, double,
                                            long long);

}  // namespace sim
