// HarmonicContact: values at hand-computed points, and exactly zero force and energy for
// r >= sigma_ij (the pair loop tests r^2 < sigma^2 before calling the evaluator).
#include "sim/interaction/harmonic_contact.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "sim/geometry/configuration.h"
#include "sim/geometry/neighbor_list.h"
#include "sim/interaction/forces.h"
#include "tests/support/dims.h"

namespace sim {
namespace {

// Hand-computed values below are exact up to a few roundings of numbers of order 1.
constexpr double kValueTol = 1e-15;
// Through positions of order 5 D_s along a diagonal: each coordinate difference loses up to
// ulp(5) ~ 9e-16, so results of order 1 carry a few 1e-15.
constexpr double kPositionTol = 1e-14;

TEST(HarmonicContact, ValuesAtHandComputedPoints) {
  const HarmonicContact contact(2.0);
  EXPECT_EQ(contact.stiffness(), 2.0);

  // K = 2, sigma = 1.2, r = 1: overlap 0.2, U = (2/2) 0.04 = 0.04, F/r = 2 * 0.2 / 1 = 0.4.
  PairTerm t = contact(1.0, 1.2);
  EXPECT_NEAR(t.energy, 0.04, kValueTol);
  EXPECT_NEAR(t.force_over_r, 0.4, kValueTol);

  // K = 2, sigma = 1.4, r = 0.5: overlap 0.9, U = 0.81, F/r = 2 * 0.9 / 0.5 = 3.6.
  t = contact(0.5, 1.4);
  EXPECT_NEAR(t.energy, 0.81, kValueTol);
  EXPECT_NEAR(t.force_over_r, 3.6, kValueTol);

  // K = 1, sigma = 1.2 (small-large), r = 1.15: overlap 0.05, U = 0.00125, F/r = 0.05 / 1.15.
  const HarmonicContact unit(1.0);
  t = unit(1.15, 1.2);
  EXPECT_NEAR(t.energy, 0.00125, kValueTol);
  EXPECT_NEAR(t.force_over_r, 0.05 / 1.15, kValueTol);
}

TEST(HarmonicContact, EnergyAndForceVanishContinuouslyAtContact) {
  const HarmonicContact contact(3.0);
  const double sigma = 1.2;
  const double r = std::nextafter(sigma, 0.0);  // one ulp inside
  const PairTerm t = contact(r, sigma);
  EXPECT_GE(t.energy, 0.0);
  EXPECT_LT(t.energy, 1e-30);
  EXPECT_GE(t.force_over_r, 0.0);
  EXPECT_LT(t.force_over_r, 1e-14);
}

template <typename T>
class HarmonicContactPairs : public ::testing::Test {};
TYPED_TEST_SUITE(HarmonicContactPairs, Dims);

// Two particles r apart along `dir`, far from any face of a sheared box.
template <int D>
Configuration<D> two_particles(double r, const Vec<D>& dir, double d0, double d1) {
  Configuration<D> c;
  c.box = LeesEdwardsBox<D>(Vec<D>::Constant(10.0), 0.37);
  c.diameter = {d0, d1};
  Vec<D> x0 = Vec<D>::Constant(3.25);
  c.position = {x0, x0 - r * dir};
  return c;
}

TYPED_TEST(HarmonicContactPairs, ZeroAtAndBeyondContactDistance) {
  constexpr int D = TypeParam::value;
  const HarmonicContact contact(1.0);
  // Diameters 1 and 1.5: sigma = 1.25 and sigma^2 are exact, so r = sigma along an axis is
  // exactly at contact.
  const double sigma = 0.5 * (1.0 + 1.5);
  const Vec<D> axis = Vec<D>::Unit(D - 1);
  const Vec<D> diagonal = Vec<D>::Ones().normalized();
  for (double r : {sigma, std::nextafter(sigma, 2.0), 1.3, 1.69}) {
    for (const Vec<D>& dir : {axis, diagonal}) {
      if (r == sigma && dir != axis) continue;  // r^2 along a diagonal rounds either way
      Configuration<D> c = two_particles<D>(r, dir, 1.0, 1.5);
      // Guard the premise: r^2 as the loop computes it is not below sigma^2.
      ASSERT_GE((c.position[0] - c.position[1]).squaredNorm(), sigma * sigma) << "r = " << r;
      NeighborList<D> list(1.5, 0.3);
      list.build(c);
      std::vector<Vec<D>> force;
      PairSums<D> sums;
      compute_forces<D, true>(c, list, contact, force, &sums);
      EXPECT_EQ(sums.touching, 0);
      EXPECT_EQ(sums.energy, 0.0);
      EXPECT_EQ(sums.virial, Mat<D>::Zero());
      EXPECT_EQ(force[0], Vec<D>::Zero());
      EXPECT_EQ(force[1], Vec<D>::Zero());
    }
  }
}

TYPED_TEST(HarmonicContactPairs, RepulsiveForceOfAnOverlappingPair) {
  constexpr int D = TypeParam::value;
  const HarmonicContact contact(2.0);
  const double r = 1.0;
  const Vec<D> dir = Vec<D>::Ones().normalized();
  Configuration<D> c = two_particles<D>(r, dir, 1.0, 1.4);  // sigma = 1.2, overlap 0.2
  NeighborList<D> list(1.4, 0.3);
  list.build(c);
  std::vector<Vec<D>> force;
  PairSums<D> sums;
  compute_forces<D, true>(c, list, contact, force, &sums);
  // |F| = K * overlap = 0.4, pushing 0 away from 1.
  EXPECT_EQ(sums.touching, 1);
  EXPECT_NEAR(sums.energy, 0.04, kPositionTol);
  EXPECT_NEAR((force[0] - 0.4 * dir).norm(), 0.0, kPositionTol);
  EXPECT_NEAR((force[1] + 0.4 * dir).norm(), 0.0, kPositionTol);
  // Virial d F^T = r |F| dir dir^T: trace 0.4, positive under compression, symmetric.
  EXPECT_NEAR(sums.virial.trace(), 0.4, kPositionTol);
  EXPECT_NEAR((sums.virial - 0.4 * dir * dir.transpose()).norm(), 0.0, kPositionTol);
  EXPECT_NEAR(sums.r2_sum, 1.0, kPositionTol);
}

}  // namespace
}  // namespace sim
