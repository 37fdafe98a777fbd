// L-BFGS relaxation (Newton's way through plastic events): the compact inverse Hessian against
// the dense BFGS update, the minimum FIRE finds, a relaxation from deep overlaps where the Hessian
// is indefinite, the energy-only force kernel, and Newton using it for its fallbacks.
#include "sim/dynamics/lbfgs.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "sim/dynamics/fire.h"
#include "sim/dynamics/newton.h"
#include "sim/dynamics/system.h"
#include "sim/protocol/prepare.h"
#include "tests/support/dims.h"
#include "tests/support/packings.h"

namespace sim {
namespace {

constexpr double kPTilde = 0.05;
constexpr int kN = 32;
// Absolute force tolerance of the same-minimum comparison: far below p~ = 0.05, and far enough
// above round-off (|F| ~ 1e-16 per contact) that the line search, which accepts a step where
// the energy change is below round-off only if the largest force falls, still gets there.
constexpr double kTightForceTol = 1e-11;
// Energies of two states with forces below kTightForceTol in one basin differ by
// ~ N f_tol^2 / lambda_min ~ 1e-16 (lambda_min >~ 1e-4 K at N = 32, p~ = 0.05) plus round-off.
constexpr double kSameEnergyTol = 1e-10;

template <typename T>
class Lbfgs : public ::testing::Test {};
TYPED_TEST_SUITE(Lbfgs, Dims);

using testing::system_of;

// A jammed packing with every coordinate moved by up to 1e-3 D_s: the basin of the packing.
template <int D>
Configuration<D> perturbed(std::uint64_t seed) {
  return testing::perturbed(testing::jammed<D>(kN, kPTilde, seed), 1e-3, seed + 1);
}

template <int D>
Configuration<D> deep_overlaps() {
  return random_placement<D>(kN, 1.4, D == 2 ? 0.9 : 0.7, 5);
}

TYPED_TEST(Lbfgs, EnergyKernelMatchesTheFullOne) {
  constexpr int D = TypeParam::value;
  System<D> s = system_of(deep_overlaps<D>());
  const double energy = s.evaluate_energy();
  const auto forces = s.force;
  const PairSums<D> sums = s.evaluate_sums();
  // The same pairs in the same order and the same operations: bit for bit.
  EXPECT_EQ(energy, sums.energy);
  EXPECT_GT(energy, 0.0);
  for (std::size_t i = 0; i < forces.size(); ++i) EXPECT_EQ(forces[i], s.force[i]) << i;
  EXPECT_EQ(s.force_evaluations, 2);
}

TYPED_TEST(Lbfgs, FindsTheMinimumFireFinds) {
  constexpr int D = TypeParam::value;
  const Configuration<D> start = perturbed<D>(9);
  System<D> by_fire = system_of(start);
  System<D> by_lbfgs = system_of(start);
  const RelaxResult rf = fire_relax(by_fire, FireParams{}, kTightForceTol, 1000000);
  LbfgsWorkspace ws;
  const RelaxResult rl = lbfgs_relax(by_lbfgs, LbfgsParams{}, kTightForceTol, 1000000, ws);
  ASSERT_TRUE(rf.converged) << rf.reason;
  ASSERT_TRUE(rl.converged) << rl.reason;
  EXPECT_LT(rl.max_force, kTightForceTol);
  // The reported largest force is that of the final positions, and every evaluation is counted.
  EXPECT_EQ(by_lbfgs.evaluate_forces(), rl.max_force);
  EXPECT_EQ(rl.force_evaluations, by_lbfgs.force_evaluations - 1);
  const double e_fire = by_fire.evaluate_sums().energy;
  const double e_lbfgs = by_lbfgs.evaluate_sums().energy;
  EXPECT_NEAR(e_lbfgs, e_fire, kSameEnergyTol * e_fire);
  this->RecordProperty("lbfgs_evaluations", std::to_string(rl.force_evaluations));
  this->RecordProperty("fire_evaluations", std::to_string(rf.force_evaluations));
}

class LbfgsDirection : public ::testing::TestWithParam<bool> {};

TEST_P(LbfgsDirection, IsTheBfgsInverseHessianTimesTheGradient) {
  // The compact form against the BFGS update written out as dense matrices,
  //   H <- (I - rho s y^T) H (I - rho y s^T) + rho s s^T  from H = gamma I, oldest pair first,
  // over the last kMemory of kPairs pairs (so the ring has wrapped and dropped pairs), each pair
  // made as lbfgs_relax makes it: y the change of the gradient between two directions. One pair
  // with s.y <= 0 is written and not kept, as lbfgs_relax does. By the AVX2 passes and by the
  // SSE2 ones (where the processor has no AVX2, both are SSE2).
  // 5 particles: the passes' loop takes 4 (12 values), the remainder the fifth.
  constexpr int kD = 3;
  constexpr std::size_t kDofs = 15;
  constexpr int kMemory = 3;
  constexpr int kPairs = 6;
  constexpr double kGamma = 0.37;
  std::mt19937_64 rng(3);
  auto uniform = [&]() { return 2.0 * unit_random(rng) - 1.0; };
  LbfgsMemory memory;
  memory.use_avx2(GetParam());
  memory.reset(kMemory, kDofs);
  Eigen::VectorXd g(kDofs);
  for (auto& v : g) v = uniform();
  // The last particle, the one after the passes' loop of whole particle pairs, is made to
  // carry the largest |d_i| (asserted below): its values 10x the others' in g and in every s.
  g.tail<kD>() *= 10.0;
  std::vector<double> d(kDofs);
  std::vector<Eigen::VectorXd> kept_s, kept_y;
  for (int j = 0; j < kPairs; ++j) {
    double largest2 = 0.0;
    memory.direction<kD>(kGamma, g.data(), d.data(), largest2);
    // y = A s for a positive-definite A (so s.y > 0), perturbed; pair 2 points the other way.
    Eigen::VectorXd s(kDofs);
    for (auto& v : s) v = uniform();
    s.tail<kD>() *= 10.0;
    Eigen::VectorXd y = (j == 2 ? -2.0 : 2.0) * s;
    for (auto& v : y) v += 0.3 * uniform();
    std::copy(s.data(), s.data() + kDofs, memory.next_s());
    std::copy(y.data(), y.data() + kDofs, memory.next_y());
    g += y;
    if (s.dot(y) > 0.0) {
      memory.push(s.dot(y), y.squaredNorm());
      kept_s.push_back(s);
      kept_y.push_back(y);
    }
  }
  ASSERT_EQ(kept_s.size(), kPairs - 1);
  ASSERT_EQ(memory.stored(), kMemory);
  double largest2 = 0.0;
  const double slope = memory.direction<kD>(kGamma, g.data(), d.data(), largest2);

  Eigen::MatrixXd h = kGamma * Eigen::MatrixXd::Identity(kDofs, kDofs);
  const Eigen::MatrixXd identity = Eigen::MatrixXd::Identity(kDofs, kDofs);
  for (std::size_t j = kept_s.size() - kMemory; j < kept_s.size(); ++j) {
    const double rho = 1.0 / kept_s[j].dot(kept_y[j]);
    const Eigen::MatrixXd left = identity - rho * kept_s[j] * kept_y[j].transpose();
    h = left * h * left.transpose() + rho * kept_s[j] * kept_s[j].transpose();
  }
  const Eigen::VectorXd expected = -h * g;
  // Both are a few dozen products of O(1) numbers, and the cross terms differences of O(1) dot
  // products: round-off ~1e-14 of |expected|.
  for (std::size_t k = 0; k < kDofs; ++k) {
    EXPECT_NEAR(d[k], expected[k], 1e-12 * expected.norm()) << k;
  }
  EXPECT_NEAR(slope, g.dot(expected), 1e-12 * g.norm() * expected.norm());
  double expected_largest2 = 0.0;
  for (std::size_t i = 0; i < kDofs / kD; ++i) {
    expected_largest2 = std::max(expected_largest2, expected.segment<kD>(kD * i).squaredNorm());
  }
  ASSERT_EQ(expected_largest2, expected.tail<kD>().squaredNorm());
  EXPECT_NEAR(largest2, expected_largest2, 1e-12 * expected.squaredNorm());
  // Without pairs, steepest descent scaled by gamma.
  memory.clear();
  memory.direction<kD>(kGamma, g.data(), d.data(), largest2);
  for (std::size_t k = 0; k < kDofs; ++k) EXPECT_EQ(d[k], -kGamma * g[k]);
}

INSTANTIATE_TEST_SUITE_P(Passes, LbfgsDirection, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& p) {
                           return std::string(p.param ? "Avx2" : "Sse2");
                         });

TYPED_TEST(Lbfgs, Avx2AndSse2GiveTheSameBits) {
  constexpr int D = TypeParam::value;
  // The passes by AVX2 and by SSE2 do the same operations on every value in the same order, so
  // a relaxation through contact changes (deep overlaps, some hundred iterations) takes the
  // same path to the same positions, bit for bit. N = 32 in 2D is 64 values, in 3D 96: the
  // passes' loops run whole, the remainders with N = 33.
  if (!simd::cpu_has_avx2()) GTEST_SKIP() << "no AVX2 here to compare with SSE2";
  for (int n : {kN, kN + 1}) {
    const Configuration<D> start = random_placement<D>(n, 1.4, D == 2 ? 0.9 : 0.7, 5);
    System<D> sse2 = system_of(start);
    System<D> avx2 = system_of(start);
    LbfgsWorkspace ws_sse2;
    LbfgsWorkspace ws_avx2;
    ws_sse2.memory.use_avx2(false);
    ws_avx2.memory.use_avx2(true);
    ASSERT_FALSE(ws_sse2.memory.uses_avx2());
    ASSERT_TRUE(ws_avx2.memory.uses_avx2());
    const RelaxResult a = lbfgs_relax(sse2, LbfgsParams{}, kTightForceTol, 1000000, ws_sse2);
    const RelaxResult b = lbfgs_relax(avx2, LbfgsParams{}, kTightForceTol, 1000000, ws_avx2);
    ASSERT_TRUE(a.converged) << a.reason;
    EXPECT_EQ(a.iterations, b.iterations) << n;
    EXPECT_EQ(a.force_evaluations, b.force_evaluations) << n;
    EXPECT_EQ(a.max_force, b.max_force) << n;
    for (int i = 0; i < n; ++i) EXPECT_EQ(sse2.config.position[i], avx2.config.position[i]) << i;
  }
}

TYPED_TEST(Lbfgs, StopsOnceTheContactsHaveSettled) {
  constexpr int D = TypeParam::value;
  // In the basin of a packing (moved by 1e-3 D_s, overlaps ~1e-2 D_s at p~ = 0.05) no contact is
  // made or broken: with settle_iterations, L-BFGS stops as settled once that many iterations
  // have kept the contacts (checked every few iterations, so within one more stride) and the
  // force has fallen below settle_below of its start, long before the tight tolerance.
  const Configuration<D> start = perturbed<D>(9);
  System<D> s = system_of(start);
  s.evaluate_energy(true);
  const std::uint64_t signature0 = s.touching_signature;
  LbfgsParams params;
  params.settle_iterations = 10;
  params.settle_below = 0.5;
  LbfgsWorkspace ws;
  const RelaxResult r = lbfgs_relax(s, params, kTightForceTol, 1000000, ws);
  ASSERT_TRUE(r.converged) << r.reason;
  EXPECT_EQ(r.reason, "contacts settled");
  EXPECT_GE(r.iterations, params.settle_iterations);
  EXPECT_LE(r.iterations, 2 * params.settle_iterations);
  EXPECT_GT(r.max_force, kTightForceTol);
  s.evaluate_energy(true);
  EXPECT_EQ(s.touching_signature, signature0);
  EXPECT_EQ(s.evaluate_forces(), r.max_force);
  // Where settle_below of the starting force is not above the target, the rule cannot end the
  // relaxation first and is not watched: the target is reached, as without it.
  System<D> strict = system_of(start);
  params.settle_below = 1e-20;
  const RelaxResult rs = lbfgs_relax(strict, params, kTightForceTol, 1000000, ws);
  ASSERT_TRUE(rs.converged) << rs.reason;
  EXPECT_EQ(rs.reason, "force below tolerance");
  EXPECT_LT(rs.max_force, kTightForceTol);
}

TYPED_TEST(Lbfgs, RelaxesDeepOverlaps) {
  constexpr int D = TypeParam::value;
  // A random placement: forces ~ K D_s, the Hessian far from positive definite, contacts made
  // and broken all the way. The energy never rises (each step passes an Armijo test), and the
  // force falls by 10^4, as Newton's fallbacks ask.
  System<D> s = system_of(deep_overlaps<D>());
  const double e0 = s.evaluate_energy();
  const double f0 = s.max_force();
  LbfgsWorkspace ws;
  const RelaxResult r = lbfgs_relax(s, LbfgsParams{}, 1e-4 * f0, 1000000, ws);
  ASSERT_TRUE(r.converged) << r.reason;
  EXPECT_LT(r.max_force, 1e-4 * f0);
  EXPECT_LT(s.evaluate_energy(), e0);
  // Every move was told to the neighbor list: the forces through it are those through a fresh
  // list (the same pairs; the sums in another order, so to round-off: |F| <~ 1 K D_s here).
  s.evaluate_forces();
  const auto kept = s.force;
  System<D> rebuilt = system_of(s.config);
  rebuilt.evaluate_forces();
  for (std::size_t i = 0; i < kept.size(); ++i) {
    EXPECT_NEAR((kept[i] - rebuilt.force[i]).norm(), 0.0, 1e-12) << i;
  }
  this->RecordProperty("iterations", std::to_string(r.iterations));
}

TYPED_TEST(Lbfgs, NewtonCrossesInstabilitiesWithIt) {
  constexpr int D = TypeParam::value;
  // From deep overlaps Newton's first factorisation has negative pivots: its fallbacks take the
  // state through, by L-BFGS by default and by FIRE without it, to the same tolerance.
  System<D> with = system_of(deep_overlaps<D>());
  const RelaxResult rw = newton_relax(with, NewtonParams{}, kTightForceTol, 1000000);
  ASSERT_TRUE(rw.converged) << rw.reason;
  EXPECT_LT(rw.max_force, kTightForceTol);
  EXPECT_NE(rw.reason.find("fell back to L-BFGS"), std::string::npos) << rw.reason;
  NewtonParams fire_only;
  fire_only.lbfgs_fallbacks = false;
  System<D> without = system_of(deep_overlaps<D>());
  const RelaxResult ro = newton_relax(without, fire_only, kTightForceTol, 1000000);
  ASSERT_TRUE(ro.converged) << ro.reason;
  EXPECT_LT(ro.max_force, kTightForceTol);
  EXPECT_EQ(ro.reason.find("L-BFGS"), std::string::npos) << ro.reason;
  EXPECT_NE(ro.reason.find("fell back to FIRE"), std::string::npos) << ro.reason;
  this->RecordProperty("evaluations_lbfgs", std::to_string(rw.force_evaluations));
  this->RecordProperty("evaluations_fire", std::to_string(ro.force_evaluations));
}

}  // namespace
}  // namespace sim
