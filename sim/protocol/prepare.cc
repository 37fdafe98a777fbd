#include "sim/protocol/prepare.h"

#include <algorithm>
#include <cmath>

namespace sim {

std::vector<double> bidisperse_diameters(int n, double size_ratio) {
  std::vector<double> d(n, 1.0);
  for (int i = n / 2; i < n; ++i) d[i] = size_ratio;
  return d;
}

template <int D>
Configuration<D> random_placement(int n, double size_ratio, double phi, std::uint64_t seed) {
  Configuration<D> c;
  c.diameter = bidisperse_diameters(n, size_ratio);
  double grain_volume = 0.0;
  for (double d : c.diameter) grain_volume += ball_volume<D>(d);
  const double length = std::pow(grain_volume / phi, 1.0 / D);
  c.box = LeesEdwardsBox<D>(Vec<D>::Constant(length));
  std::mt19937_64 rng(seed);
  c.position.resize(n);
  for (auto& x : c.position) {
    for (int a = 0; a < D; ++a) x[a] = unit_random(rng) * length;
  }
  return c;
}

namespace {

RelaxMethod dynamics_method(io::RelaxMethod method) {
  switch (method) {
    case io::RelaxMethod::kFire:
      return RelaxMethod::kFire;
    case io::RelaxMethod::kDampedVerlet:
      return RelaxMethod::kDampedVerlet;
    case io::RelaxMethod::kNewton:
      return RelaxMethod::kNewton;
  }
  return RelaxMethod::kFire;
}

}  // namespace

RelaxSettings relax_settings(const io::SceneSpec& spec) {
  RelaxSettings s;
  const auto& r = spec.relax;
  s.method = dynamics_method(r.method);
  s.force_tol = r.force_tol;
  s.pressure_tol = r.pressure_tol;
  s.max_iterations = r.max_iterations;
  s.max_rescales = r.max_rescales;
  s.fire.dt = r.fire.dt;
  s.fire.dt_max = r.fire.dt_max;
  s.fire.dt_min = r.fire.dt_min;
  s.fire.n_delay = r.fire.n_delay;
  s.fire.f_inc = r.fire.f_inc;
  s.fire.f_dec = r.fire.f_dec;
  s.fire.alpha_start = r.fire.alpha_start;
  s.fire.f_alpha = r.fire.f_alpha;
  s.fire.max_uphill = r.fire.max_uphill;
  s.damping = r.damped_verlet.damping;
  s.damped_dt = r.damped_verlet.dt;
  s.large_mass = spec.particles.density * std::pow(spec.particles.size_ratio, spec.dimension);
  return s;
}

template <int D>
System<D> make_system(const io::SceneSpec& spec, Configuration<D> configuration) {
  auto masses = grain_masses<D>(configuration.diameter, spec.particles.density);
  return System<D>(std::move(configuration), std::move(masses), spec.particles.stiffness,
                   spec.neighbor.skin);
}

template <int D>
PressureRelaxResult prepare(System<D>& system, const io::SceneSpec& spec) {
  RelaxSettings s = relax_settings(spec);
  s.method = dynamics_method(spec.prepare.method);
  s.force_tol = spec.prepare.force_tol;
  s.pressure_tol = spec.prepare.pressure_tol;
  s.max_rescales = spec.prepare.max_rescales;
  s.max_scale_step = 1e-2;
  const double p_target = spec.particles.stiffness * spec.p_tilde;
  if (s.method != RelaxMethod::kNewton) return relax_at_pressure<D>(system, p_target, s, nullptr);
  // Newton needs a rigid contact network near equilibrium, which the compression from a random
  // placement reaches only at its end: FIRE compresses to the target pressure at a force
  // tolerance kNewtonHandover times looser, then Newton finishes.
  constexpr double kNewtonHandover = 100.0;
  RelaxSettings coarse = s;
  coarse.method = RelaxMethod::kFire;
  coarse.force_tol = kNewtonHandover * s.force_tol;
  const PressureRelaxResult first = relax_at_pressure<D>(system, p_target, coarse, nullptr);
  if (!first.converged) return first;
  s.max_rescales = std::max(1, s.max_rescales - first.rescales);
  PressureRelaxResult out = relax_at_pressure<D>(system, p_target, s, nullptr);
  out.rescales += first.rescales;
  out.relaxations += first.relaxations;
  out.iterations += first.iterations;
  out.force_evaluations += first.force_evaluations;
  out.scale *= first.scale;
  return out;
}

template Configuration<2> random_placement<2>(int, double, double, std::uint64_t);
template Configuration<3> random_placement<3>(int, double, double, std::uint64_t);
template System<2> make_system<2>(const io::SceneSpec&, Configuration<2>);
template System<3> make_system<3>(const io::SceneSpec&, Configuration<3>);
template PressureRelaxResult prepare<2>(System<2>&, const io::SceneSpec&);
template PressureRelaxResult prepare<3>(System<3>&, const io::SceneSpec&);

}  // namespace sim
