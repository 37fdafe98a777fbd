#include "sim/dynamics/fire.h"

#include <algorithm>
#include <cmath>

namespace sim {

template <int D>
RelaxResult fire_relax(System<D>& system, const FireParams& params, double force_tol,
                       long long max_iterations) {
  const long long evals_before = system.force_evaluations;
  auto& x = system.config.position;
  const auto& inv_m = system.inverse_mass;
  const std::size_t n = x.size();
  std::vector<Vec<D>> v(n, Vec<D>::Zero());

  double fmax = system.evaluate_forces();
  double dt = params.dt;
  double alpha = params.alpha_start;
  long long n_positive = 0;
  long long n_uphill = 0;
  long long it = 0;
  const auto& f = system.force;

  auto finish = [&](bool converged, const char* reason) {
    return relax_result(converged, it, fmax, system.force_evaluations - evals_before, reason);
  };

  if (fmax < force_tol) return finish(true, "force below tolerance");
  for (it = 1; it <= max_iterations; ++it) {
    double power = 0.0;
    for (std::size_t i = 0; i < n; ++i) power += f[i].dot(v[i]);
    double max_step = 0.0;
    if (power > 0.0) {
      n_uphill = 0;
      if (++n_positive > params.n_delay) {
        dt = std::min(dt * params.f_inc, params.dt_max);
        alpha *= params.f_alpha;
      }
    } else {
      n_positive = 0;
      if (++n_uphill > params.max_uphill) return finish(false, "too many uphill steps");
      if (it > params.n_delay) {
        dt = std::max(dt * params.f_dec, params.dt_min);
        alpha = params.alpha_start;
      }
      // Half step back, then restart from rest.
      double vmax2 = 0.0;
      for (std::size_t i = 0; i < n; ++i) {
        x[i] -= 0.5 * dt * v[i];
        vmax2 = std::max(vmax2, v[i].squaredNorm());
        v[i].setZero();
      }
      max_step += 0.5 * dt * std::sqrt(vmax2);
    }
    // Semi-implicit Euler with mixing after the velocity update.
    double v2 = 0.0;
    double f2 = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      v[i] += dt * inv_m[i] * f[i];
      v2 += v[i].squaredNorm();
      f2 += f[i].squaredNorm();
    }
    const double mix = f2 > 0.0 ? alpha * std::sqrt(v2 / f2) : 0.0;
    double vmax2 = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      v[i] = (1.0 - alpha) * v[i] + mix * f[i];
      x[i] += dt * v[i];
      vmax2 = std::max(vmax2, v[i].squaredNorm());
    }
    max_step += dt * std::sqrt(vmax2);
    system.note_moved(max_step);
    fmax = system.evaluate_forces();
    if (!std::isfinite(fmax)) return finish(false, "non-finite force");
    if (fmax < force_tol) return finish(true, "force below tolerance");
  }
  it = max_iterations;
  return finish(false, "iteration limit reached");
}

template RelaxResult fire_relax<2>(System<2>&, const FireParams&, double, long long);
template RelaxResult fire_relax<3>(System<3>&, const FireParams&, double, long long);

}  // namespace sim
