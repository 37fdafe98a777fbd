// Relaxation: FIRE lowers the energy at every step and stops with the largest force below
// tolerance; damped Verlet integrates a damped oscillator to second order and finds the same
// minimum as FIRE; the relaxed state does not depend on the order of the particles.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "sim/dynamics/damped_verlet.h"
#include "sim/dynamics/fire.h"
#include "sim/dynamics/pressure_control.h"
#include "sim/dynamics/system.h"
#include "sim/observe/mechanics.h"
#include "sim/protocol/prepare.h"
#include "tests/support/dims.h"
#include "tests/support/packings.h"

namespace sim {
namespace {

constexpr double kStiffness = 1.0;
constexpr double kSkin = 0.3;
constexpr double kPTilde = 0.05;
constexpr int kN = 32;

// The energy is a sum of <~ 100 pair terms, each (K/2) delta^2 with delta ~ 0.05 computed from
// positions of order 5 (relative error ~ 5 eps / 0.05 ~ 2e-14 per term): a relative change below
// 1e-12 is round-off, not an increase.
constexpr double kEnergyRoundoff = 1e-12;
// Absolute force tolerance of the FIRE runs (K D_s): far below p~, well above round-off of
// forces of order p~ (~1e-17).
constexpr double kFireForceTol = 1e-10;
// Force tolerance of the lower-level relaxations, relative to p D_s^(d-1) (the scene's unit).
constexpr double kRelativeForceTol = 1e-9;
// Pressure tolerance of those relaxations: tight, so that p differs between two relaxations by
// far less than the effect being compared.
constexpr double kTightPressureTol = 1e-8;
// Two relaxations into one minimum differ in energy by ~ N f_tol^2 / lambda_min (f_tol ~ 5e-11,
// lambda_min >~ 1e-4 K: ~1e-15 relative) plus round-off (~1e-14); distinct minima of N = 32
// differ by far more (energy drops of plastic events are >~ 1e-6 relative). 1e-10 separates.
constexpr double kSameMinimumEnergyTol = 1e-10;
// The stress ratio tracks the residual force with a factor of a few (NUMERICS.md: an rms
// residual of 5e-6 p D gave |d mu| < 1e-5); at 1e-9 p D that is ~1e-8, and p is equal to 1e-8.
// 1e-7 leaves a factor 10 (measured: ~1e-14).
constexpr double kSameMinimumMuTol = 1e-7;

template <typename T>
class Relaxation : public ::testing::Test {};
TYPED_TEST_SUITE(Relaxation, Dims);

using testing::system_of;

RelaxSettings tight_settings(RelaxMethod method) {
  RelaxSettings s;
  s.method = method;
  s.force_tol = kRelativeForceTol;
  s.pressure_tol = kTightPressureTol;
  s.max_rescales = 2000;
  s.max_scale_step = 1e-2;
  return s;
}

// A packing at p~ = 0.05, relaxed tightly by FIRE from a dense random placement.
template <int D>
Configuration<D> jammed(std::uint64_t seed) {
  return testing::jammed<D>(kN, kPTilde, seed);
}

template <int D>
double energy(System<D>& s) {
  return s.evaluate_sums().energy;
}

TYPED_TEST(Relaxation, FireEnergyNeverIncreasesAndForcesEndBelowTolerance) {
  constexpr int D = TypeParam::value;
  // Deeply overlapping random placement: large forces, so FIRE's uphill restarts happen.
  const Configuration<D> start = random_placement<D>(kN, 1.4, D == 2 ? 0.9 : 0.7, 5);
  const FireParams params;
  System<D> full = system_of(start);
  const double e_start = energy(full);
  const RelaxResult r = fire_relax(full, params, kFireForceTol, 100000);
  ASSERT_TRUE(r.converged) << r.reason;
  EXPECT_LT(r.max_force, kFireForceTol);
  EXPECT_EQ(full.evaluate_forces(), r.max_force);  // the reported force is the state's
  const double e_end = energy(full);
  EXPECT_LT(e_end, 0.5 * e_start);
  EXPECT_GT(e_end, 0.0);  // phi above jamming: a packing under pressure

  // FIRE is deterministic and starts from rest, so fire_relax with max_iterations = k stops in
  // the state of iteration k of the full run. Every iteration for the first 60 (where the
  // energy falls fastest and the restarts cluster), then every stride-th.
  std::vector<long long> ks;
  const long long k_total = r.iterations;
  const long long stride = std::max<long long>(1, k_total / 40);
  for (long long k = 0; k <= k_total; k += (k < 60 ? 1 : stride)) ks.push_back(k);
  ks.push_back(k_total);
  double previous = std::numeric_limits<double>::infinity();
  for (long long k : ks) {
    System<D> s = system_of(start);
    fire_relax(s, params, kFireForceTol, k);
    const double e = energy(s);
    EXPECT_LE(e, previous * (1.0 + kEnergyRoundoff)) << "energy rose at iteration " << k;
    previous = e;
  }
  EXPECT_NEAR(previous, e_end, kEnergyRoundoff * e_end);  // k_total reproduces the full run
}

TEST(DampedVerlet, MatchesTheDampedOscillatorToSecondOrder) {
  // Two unit disks (mass 1) overlapping by 0.1 along x, at rest: their separation xi = r - 1
  // obeys xi'' = -(2K/m) xi - (B/m) xi' while they touch. B = 4 is overdamped (B^2 > 8 K m),
  // so xi rises monotonically to 0 and the pair never separates: the motion is exactly linear.
  const double k = kStiffness;
  const double b = 4.0;
  const double root = std::sqrt(b * b - 8.0 * k);
  const double l1 = 0.5 * (-b + root);
  const double l2 = 0.5 * (-b - root);
  const double xi0 = -0.1;
  auto exact = [&](double t) {
    return xi0 * (l2 * std::exp(l1 * t) - l1 * std::exp(l2 * t)) / (l2 - l1);
  };
  const double t_end = 2.0;
  std::vector<double> errors;
  for (double dt : {0.02, 0.01, 0.005}) {
    Configuration<2> c;
    c.box = LeesEdwardsBox<2>(Vec<2>(10.0, 10.0), 0.0);
    c.diameter = {1.0, 1.0};
    c.position = {Vec<2>(5.45, 5.0), Vec<2>(4.55, 5.0)};
    System<2> s(c, {1.0, 1.0}, k, kSkin);
    DampedVerletParams params;
    params.dt = dt;
    params.damping_coefficient = b;
    const auto steps = static_cast<long long>(std::llround(t_end / dt));
    const RelaxResult r = damped_verlet_relax(s, params, 0.0, steps);  // tolerance 0: run on
    EXPECT_FALSE(r.converged);
    EXPECT_EQ(r.iterations, steps);
    const Vec<2> d = s.config.position[0] - s.config.position[1];
    EXPECT_NEAR(d[1], 0.0, 1e-15);  // motion stays on the line of centers
    // Momentum is conserved by the pair force and the drag (equal masses, opposite velocities).
    EXPECT_NEAR(0.5 * (s.config.position[0][0] + s.config.position[1][0]), 5.0, 1e-14);
    errors.push_back(std::abs((d.norm() - 1.0) - exact(t_end)));
  }
  // Second order: halving dt divides the error by ~4 (3 to 5 allows for the next order).
  for (std::size_t i = 1; i < errors.size(); ++i) {
    const double ratio = errors[i - 1] / errors[i];
    EXPECT_GT(ratio, 3.0) << "dt halving " << i;
    EXPECT_LT(ratio, 5.0) << "dt halving " << i;
  }
  // Size: a global error C dt^2 with C <~ |xi0| (|l1| + |l2|)^2 / 12 ~ 0.13 is <~ 5e-5 at
  // dt = 0.02 (measured: 1e-5).
  EXPECT_LT(errors.front(), 1e-4);
  for (std::size_t i = 0; i < errors.size(); ++i) {
    char text[32];
    std::snprintf(text, sizeof text, "%.3g", errors[i]);
    RecordProperty("error_" + std::to_string(i), text);
  }
}

TYPED_TEST(Relaxation, DampedVerletAndFireFindTheSameMinimum) {
  constexpr int D = TypeParam::value;
  const Configuration<D> packing = jammed<D>(9);
  // A mild perturbation (0.01 D_s per coordinate, a fifth of the typical overlap) keeps the
  // state in the basin of the packing.
  const Configuration<D> start = testing::perturbed(packing, 0.01, 1);
  const double p = kStiffness * kPTilde;
  RelaxSettings fire_settings = tight_settings(RelaxMethod::kFire);
  RelaxSettings dv_settings = tight_settings(RelaxMethod::kDampedVerlet);
  dv_settings.large_mass = std::pow(1.4, D);  // B = 5 sqrt(M p), as the paper
  System<D> by_fire = system_of(start);
  System<D> by_dv = system_of(start);
  const RelaxResult rf = relax_fixed_box(by_fire, p, fire_settings);
  const RelaxResult rv = relax_fixed_box(by_dv, p, dv_settings);
  ASSERT_TRUE(rf.converged) << rf.reason;
  ASSERT_TRUE(rv.converged) << rv.reason;
  EXPECT_LT(rv.max_force, kRelativeForceTol * p);
  const PairSums<D> sf = by_fire.evaluate_sums();
  const PairSums<D> sv = by_dv.evaluate_sums();
  EXPECT_NEAR(sv.energy, sf.energy, kSameMinimumEnergyTol * sf.energy);
  const auto mf = measure_mechanics(by_fire.config, sf, kStiffness);
  const auto mv = measure_mechanics(by_dv.config, sv, kStiffness);
  EXPECT_NEAR(mv.stress_ratio, mf.stress_ratio, kSameMinimumMuTol);
  EXPECT_NEAR(mv.pressure, mf.pressure, kSameMinimumMuTol * mf.pressure);
  // And the perturbation relaxed back to the packing's minimum.
  System<D> original = system_of(packing);
  EXPECT_NEAR(sf.energy, energy(original), kSameMinimumEnergyTol * sf.energy);
}

TYPED_TEST(Relaxation, ParticleOrderDoesNotMatter) {
  constexpr int D = TypeParam::value;
  // Permuting particles within each species changes only the summation order (forces, FIRE's
  // global sums). Under small strain steps before any plastic event, mu(gamma), p~ and the
  // energy agree to the relaxation tolerance.
  const Configuration<D> packing = jammed<D>(13);
  std::vector<int> perm(kN);
  std::iota(perm.begin(), perm.end(), 0);
  std::mt19937_64 rng(3);
  std::shuffle(perm.begin(), perm.begin() + kN / 2, rng);
  std::shuffle(perm.begin() + kN / 2, perm.end(), rng);
  Configuration<D> permuted = packing;
  for (int i = 0; i < kN; ++i) permuted.position[i] = packing.position[perm[i]];
  ASSERT_EQ(permuted.diameter, packing.diameter);  // species preserved

  System<D> a = system_of(packing);
  System<D> b = system_of(permuted);
  const RelaxSettings settings = tight_settings(RelaxMethod::kFire);
  const double p = kStiffness * kPTilde;
  const double d_gamma = 1e-4;  // mu rises ~3e-4 per step at p~ = 0.05: no event in 10 steps
  double previous_mu = -std::numeric_limits<double>::infinity();
  for (int step = 1; step <= 10; ++step) {
    const double gamma = step * d_gamma;
    Mechanics<D> m[2];
    System<D>* systems[2] = {&a, &b};
    for (int k = 0; k < 2; ++k) {
      System<D>& s = *systems[k];
      s.config.shear_affine(gamma - s.config.box.strain(), gamma);
      s.note_moved(0.0);
      PairSums<D> sums;
      const auto r = relax_at_pressure<D>(s, p, settings, &sums);
      ASSERT_TRUE(r.converged) << r.reason;
      m[k] = measure_mechanics(s.config, sums, kStiffness);
    }
    EXPECT_NEAR(m[1].stress_ratio, m[0].stress_ratio, kSameMinimumMuTol) << "step " << step;
    EXPECT_NEAR(m[1].p_tilde, m[0].p_tilde, kSameMinimumMuTol * kPTilde) << "step " << step;
    EXPECT_NEAR(m[1].energy, m[0].energy, kSameMinimumEnergyTol * m[0].energy) << "step " << step;
    // Premise: elastic loading, mu increasing step by step (no plastic event).
    EXPECT_GT(m[0].stress_ratio, previous_mu) << "a plastic event at step " << step;
    previous_mu = m[0].stress_ratio;
  }
}

}  // namespace
}  // namespace sim
