// Systems and jammed packings for the physics tests: unit stiffness and density, skin 0.3.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <random>

#include "sim/dynamics/pressure_control.h"
#include "sim/dynamics/system.h"
#include "sim/protocol/prepare.h"

namespace sim::testing {

inline constexpr double kTestStiffness = 1.0;
inline constexpr double kTestSkin = 0.3;

template <int D>
System<D> system_of(const Configuration<D>& c) {
  return System<D>(c, grain_masses<D>(c.diameter, 1.0), kTestStiffness, kTestSkin);
}

// A packing of n grains at p~, relaxed by FIRE to force_tol 1e-9 (relative to p D_s^(d-1)) and
// pressure within 1e-8, from a dense random placement (phi 0.86 in 2D, 0.66 in 3D).
template <int D>
Configuration<D> jammed(int n, double p_tilde, std::uint64_t seed) {
  const double phi = D == 2 ? 0.86 : 0.66;
  System<D> s = system_of(random_placement<D>(n, 1.4, phi, seed));
  RelaxSettings settings;
  settings.method = RelaxMethod::kFire;
  settings.force_tol = 1e-9;
  settings.pressure_tol = 1e-8;
  settings.max_rescales = 2000;
  settings.max_scale_step = 1e-2;
  const auto r = relax_at_pressure<D>(s, kTestStiffness * p_tilde, settings, nullptr);
  EXPECT_TRUE(r.converged) << r.reason;
  return s.config;
}

// c with every coordinate of every position moved by amplitude * u, u uniform in [-1, 1)
// (mt19937_64 from `seed`, drawn position by position, coordinate by coordinate).
template <int D>
Configuration<D> perturbed(Configuration<D> c, double amplitude, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  for (auto& x : c.position) {
    for (int a = 0; a < D; ++a) x[a] += amplitude * (2.0 * unit_random(rng) - 1.0);
  }
  return c;
}

}  // namespace sim::testing
