// BlockLdlt: the factorisation by particle blocks solves with contact Hessians of jammed
// packings (2D and 3D) to round-off, refactorises new values on the analysed pattern, counts
// the non-positive eigenvalues of an indefinite matrix exactly (Sylvester), keeps the stiff
// components of particles that only the shift holds, keeps its ordering for a nearby pattern
// (and orders again where that would fill in far more), and refuses input it cannot factorise; its
// 3D SSE2 and AVX2 kernels, and ContactHessian's product, give the same bits.
#include "sim/dynamics/block_ldlt.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cstring>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "sim/dynamics/contact_hessian.h"
#include "tests/support/dims.h"
#include "tests/support/packings.h"

namespace sim {
namespace {

// Backward error ||A x - b|| / (||A|| ||x||) of a solve: a backward-stable factorisation gives
// ~ (entries per row of L, <~ 300) x eps ~ 1e-13 at worst; a wrong or missing block gives O(1).
constexpr double kBackwardErrorTol = 1e-11;
constexpr double kHessianShift = 1e-10;  // in K: Newton's shift (NewtonParams::shift)

Eigen::VectorXd random_vector(Eigen::Index n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::VectorXd b(n);
  for (Eigen::Index i = 0; i < n; ++i) b[i] = normal(rng);
  return b;
}

template <int D>
double backward_error(const BlockLdlt<D>& factor, const Eigen::SparseMatrix<double>& lower,
                      const Eigen::VectorXd& b) {
  Eigen::VectorXd x;
  factor.solve(b, x);
  const Eigen::MatrixXd a = Eigen::MatrixXd(lower).selfadjointView<Eigen::Lower>();
  return (a * x - b).norm() / (a.norm() * x.norm());
}

template <int D>
ContactHessian<D> hessian_of(const Configuration<D>& c, double shift) {
  System<D> s = testing::system_of(c);
  s.evaluate_forces();
  ContactHessian<D> hessian;
  hessian.assemble(s.config, s.list, testing::kTestStiffness, shift * testing::kTestStiffness,
                   /*stabilize_rattlers=*/true);
  return hessian;
}

template <typename T>
class BlockLdltTest : public ::testing::Test {};
TYPED_TEST_SUITE(BlockLdltTest, Dims);

TYPED_TEST(BlockLdltTest, SolvesWithTheHessianOfAJammedPacking) {
  constexpr int D = TypeParam::value;
  // p~ = 1e-3 leaves rattlers: particles with no contact or one, held only by the shift, whose
  // blocks are singular to 1e-10. Their solution components are ~1e10 times the right-hand
  // side, and the backward error still has to be round-off.
  for (const double p_tilde : {0.05, 1e-3}) {
    const ContactHessian<D> hessian =
        hessian_of<D>(testing::jammed<D>(D == 2 ? 256 : 128, p_tilde, 3), kHessianShift);
    BlockLdlt<D> factor;
    factor.analyze(hessian.lower());
    ASSERT_TRUE(factor.factorize(hessian.lower()));
    EXPECT_EQ(factor.non_positive_pivots(), 0);
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      const Eigen::VectorXd b = random_vector(hessian.lower().rows(), seed);
      EXPECT_LT(backward_error(factor, hessian.lower(), b), kBackwardErrorTol) << p_tilde;
    }
    // Every touching pair's block of H is in L (fill only adds).
    EXPECT_GE(factor.block_nonzeros(), static_cast<long long>(hessian.keys().size()));
    EXPECT_GT(factor.factorisation_flops(), factor.solve_flops());
  }
}

TYPED_TEST(BlockLdltTest, RefactorisesNewValuesOnTheAnalysedPattern) {
  constexpr int D = TypeParam::value;
  const ContactHessian<D> h = hessian_of<D>(testing::jammed<D>(64, 0.05, 5), kHessianShift);
  BlockLdlt<D> factor;
  factor.analyze(h.lower());
  ASSERT_TRUE(factor.factorize(h.lower()));
  // Same pattern, other values: the diagonal raised (still positive definite, other factor).
  Eigen::SparseMatrix<double> other = h.lower();
  for (int k = 0; k < other.outerSize(); ++k) other.coeffRef(k, k) += 0.5 + 0.01 * k;
  ASSERT_TRUE(factor.factorize(other));
  EXPECT_LT(backward_error(factor, other, random_vector(other.rows(), 4)), kBackwardErrorTol);
  // A different pattern needs analyze() again.
  Eigen::SparseMatrix<double> fewer = h.lower();
  fewer.prune([](Eigen::Index row, Eigen::Index col, double) { return row == col; });
  EXPECT_THROW(factor.factorize(fewer), std::invalid_argument);
}

// x = A^-1 b by a fresh factor of `a` (its own ordering).
template <int D>
Eigen::VectorXd fresh_solve(const Eigen::SparseMatrix<double>& a, const Eigen::VectorXd& b) {
  BlockLdlt<D> factor;
  factor.analyze(a);
  EXPECT_TRUE(factor.factorize(a));
  Eigen::VectorXd x;
  factor.solve(b, x);
  return x;
}

bool same_bits(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

TYPED_TEST(BlockLdltTest, KeepsTheOrderingOfANearbyPattern) {
  constexpr int D = TypeParam::value;
  const int n = D == 2 ? 256 : 128;
  const ContactHessian<D> h = hessian_of<D>(testing::jammed<D>(n, 1e-3, 3), kHessianShift);
  BlockLdlt<D> factor;
  factor.analyze(h.lower(), /*keep_ordering=*/true);  // nothing to keep yet: AMD
  EXPECT_EQ(factor.orderings(), 1);
  const double ordered_flops = factor.factorisation_flops();
  // Three pairs' off-diagonal blocks gone, and the diagonal raised by 1.5 K so that the matrix
  // stays positive definite (dropping a block -B adds a matrix of eigenvalues +-|B|, |B| a
  // stiffness K plus the much smaller stress term).
  const std::vector<typename ContactHessian<D>::Key> broken = {h.keys()[0], h.keys()[n / 3],
                                                               h.keys()[n / 2]};
  Eigen::SparseMatrix<double> nearby = h.lower();
  nearby.prune([&](Eigen::Index row, Eigen::Index col, double) {
    const auto a = static_cast<std::uint32_t>(std::min(row, col) / D);
    const auto b = static_cast<std::uint32_t>(std::max(row, col) / D);
    for (const auto& [p, q] : broken) {
      if (a != b && a == std::min(p, q) && b == std::max(p, q)) return false;
    }
    return true;
  });
  ASSERT_LT(nearby.nonZeros(), h.lower().nonZeros());
  for (int k = 0; k < nearby.outerSize(); ++k) {
    nearby.coeffRef(k, k) += 1.5 * testing::kTestStiffness;
  }
  factor.analyze(nearby, /*keep_ordering=*/true);
  EXPECT_EQ(factor.orderings(), 1);  // kept: fewer pairs fill in no more
  EXPECT_LE(factor.factorisation_flops(), BlockLdlt<D>::kReorderGrowth * ordered_flops);
  ASSERT_TRUE(factor.factorize(nearby));
  EXPECT_EQ(factor.non_positive_pivots(), 0);
  const Eigen::VectorXd b = random_vector(nearby.rows(), 5);
  EXPECT_LT(backward_error(factor, nearby, b), kBackwardErrorTol);
  // Forgotten, the ordering is AMD's of the pattern alone: the solution of a fresh factor, bit
  // for bit.
  factor.forget_ordering();
  factor.analyze(nearby, /*keep_ordering=*/true);
  EXPECT_EQ(factor.orderings(), 2);
  ASSERT_TRUE(factor.factorize(nearby));
  Eigen::VectorXd x;
  factor.solve(b, x);
  EXPECT_TRUE(same_bits(x, fresh_solve<D>(nearby, b)));
  // Another packing's pattern: the kept order would fill in far more, so AMD orders again.
  const ContactHessian<D> other = hessian_of<D>(testing::jammed<D>(n, 1e-3, 4), kHessianShift);
  factor.analyze(other.lower(), /*keep_ordering=*/true);
  EXPECT_EQ(factor.orderings(), 3);
  ASSERT_TRUE(factor.factorize(other.lower()));
  factor.solve(b, x);
  EXPECT_TRUE(same_bits(x, fresh_solve<D>(other.lower(), b)));
}

TYPED_TEST(BlockLdltTest, CountsTheNonPositiveEigenvaluesOfAnIndefiniteMatrix) {
  constexpr int D = TypeParam::value;
  const ContactHessian<D> h = hessian_of<D>(testing::jammed<D>(64, 0.05, 7), kHessianShift);
  // H - sigma I for sigma between eigenvalues: as many non-positive pivots as eigenvalues below
  // sigma (Sylvester's law of inertia), whatever the block structure does.
  const Eigen::MatrixXd dense = Eigen::MatrixXd(h.lower()).selfadjointView<Eigen::Lower>();
  const Eigen::VectorXd lambda =
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(dense).eigenvalues();
  BlockLdlt<D> factor;
  factor.analyze(h.lower());
  const double gap = 1e-6 * lambda.cwiseAbs().maxCoeff();
  for (int below : {D + 1, 10, 40}) {
    // The translations are D equal eigenvalues (the shift), and others may be close: sigma goes
    // in the first clear gap at or above `below`.
    while (!(lambda[below] - lambda[below - 1] > gap)) ++below;
    const double sigma = 0.5 * (lambda[below - 1] + lambda[below]);
    Eigen::SparseMatrix<double> shifted = h.lower();
    for (int k = 0; k < shifted.outerSize(); ++k) shifted.coeffRef(k, k) -= sigma;
    ASSERT_TRUE(factor.factorize(shifted));
    EXPECT_EQ(factor.non_positive_pivots(), below);
  }
}

// The SSE2 and AVX2 kernels do the same operations on each element, so they must give the same
// factor and solutions bit for bit (runs are then the same on every x86-64), here on a packing
// with rattlers and on an indefinite matrix.
TEST(BlockLdltKernels, Avx2AndSse2GiveTheSameBits) {
  BlockLdlt<3> probe;
  if (!probe.uses_avx2()) GTEST_SKIP() << "this processor has no AVX2: nothing to compare";
  const ContactHessian<3> h = hessian_of<3>(testing::jammed<3>(128, 1e-3, 3), kHessianShift);
  Eigen::SparseMatrix<double> indefinite = h.lower();
  for (int k = 0; k < indefinite.outerSize(); ++k) indefinite.coeffRef(k, k) -= 1e-3;
  const std::vector<const Eigen::SparseMatrix<double>*> matrices = {&h.lower(), &indefinite};
  for (const Eigen::SparseMatrix<double>* a : matrices) {
    BlockLdlt<3> wide;
    BlockLdlt<3> narrow;
    narrow.use_avx2(false);
    ASSERT_TRUE(wide.uses_avx2());
    ASSERT_FALSE(narrow.uses_avx2());
    wide.analyze(*a);
    narrow.analyze(*a);
    ASSERT_TRUE(wide.factorize(*a));
    ASSERT_TRUE(narrow.factorize(*a));
    EXPECT_EQ(wide.non_positive_pivots(), narrow.non_positive_pivots());
    for (std::uint64_t seed = 1; seed <= 2; ++seed) {
      const Eigen::VectorXd b = random_vector(a->rows(), seed);
      Eigen::VectorXd x_wide;
      Eigen::VectorXd x_narrow;
      wide.solve(b, x_wide);
      narrow.solve(b, x_narrow);
      ASSERT_EQ(x_wide.size(), x_narrow.size());
      EXPECT_EQ(std::memcmp(x_wide.data(), x_narrow.data(), sizeof(double) * x_wide.size()), 0);
    }
  }
}

// ContactHessian::multiply, from the pairs' blocks, is the product with the assembled matrix
// (to round-off: other sums of the same terms); in 3D its SSE2 and AVX2 kernels give the same
// bits.
TEST(BlockLdltKernels, HessianProductFromThePairsIsTheMatrixProduct2D) {
  for (const double p_tilde : {0.05, 1e-3}) {
    const ContactHessian<2> h = hessian_of<2>(testing::jammed<2>(256, p_tilde, 3), kHessianShift);
    const Eigen::VectorXd x = random_vector(h.lower().rows(), 5);
    const Eigen::VectorXd exact = h.lower().selfadjointView<Eigen::Lower>() * x;
    Eigen::VectorXd y;
    h.multiply(x, y);
    // As in 3D below: <~ 10 terms of size <~ K max|x| per entry.
    EXPECT_LT((y - exact).cwiseAbs().maxCoeff(), 2e-12 * x.cwiseAbs().maxCoeff()) << p_tilde;
  }
}

TEST(BlockLdltKernels, HessianProductFromThePairsIsTheMatrixProduct) {
  for (const double p_tilde : {0.05, 1e-3}) {
    ContactHessian<3> h = hessian_of<3>(testing::jammed<3>(128, p_tilde, 3), kHessianShift);
    const Eigen::VectorXd x = random_vector(h.lower().rows(), 5);
    const Eigen::VectorXd exact = h.lower().selfadjointView<Eigen::Lower>() * x;
    Eigen::VectorXd wide;
    h.multiply(x, wide);
    // Each entry sums <~ 20 terms of size <~ K max|x|: round-off <~ 20 eps K max|x| ~ 4e-15
    // max|x|. 2e-12 leaves a factor 500; a wrong or missing block gives ~ K max|x|.
    EXPECT_LT((wide - exact).cwiseAbs().maxCoeff(), 2e-12 * x.cwiseAbs().maxCoeff()) << p_tilde;
    if (!h.uses_avx2()) continue;  // no AVX2 here: the SSE2 kernel alone, nothing to compare
    h.use_avx2(false);
    ASSERT_FALSE(h.uses_avx2());
    Eigen::VectorXd narrow;
    h.multiply(x, narrow);
    ASSERT_EQ(narrow.size(), wide.size());
    EXPECT_EQ(std::memcmp(narrow.data(), wide.data(), sizeof(double) * wide.size()), 0);
  }
}

TEST(BlockLdltErrors, RefusesWhatItCannotFactorise) {
  BlockLdlt<2> factor;
  // Rows not a multiple of D.
  Eigen::SparseMatrix<double> odd(5, 5);
  odd.setIdentity();
  EXPECT_THROW(factor.analyze(odd), std::invalid_argument);
  // An entry above the diagonal block: not a lower triangle.
  Eigen::SparseMatrix<double> upper(4, 4);
  upper.setIdentity();
  upper.insert(0, 3) = 0.5;
  upper.makeCompressed();
  EXPECT_THROW(factor.analyze(upper), std::invalid_argument);
  // A zero pivot fails the factorisation.
  Eigen::SparseMatrix<double> singular(4, 4);
  singular.setIdentity();
  singular.coeffRef(2, 2) = 0.0;
  factor.analyze(singular);
  EXPECT_FALSE(factor.factorize(singular));
  // A non-finite entry too.
  singular.coeffRef(2, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(factor.factorize(singular));
}

}  // namespace
}  // namespace sim
