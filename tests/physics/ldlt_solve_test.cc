// ChainedLdltSolve against Eigen's own solve with the same factorisation: on contact Hessians of
// jammed packings (2D and 3D, where nearly every column of L lies in a chain of one particle's D
// coordinates) and on a random sparse matrix without that structure (single columns, and chains
// in the dense tail of its factor): every chain width is solved.
#include "sim/dynamics/ldlt_solve.h"

#include <gtest/gtest.h>

#include <array>
#include <random>
#include <vector>

#include "sim/dynamics/contact_hessian.h"
#include "tests/support/dims.h"
#include "tests/support/packings.h"

namespace sim {
namespace {

// The two solves take the same products in another order: they differ by ~ (entries per row,
// <~ 300) x eps x cond(A). The shift below makes cond(A) <~ 1e3 for the Hessians (largest
// eigenvalue ~ 2 z K ~ 15 K, smallest >= the shift), so ~ 1e-10 at worst; a wrong or missing
// term gives an O(1) difference.
constexpr double kSameSolveTol = 1e-9;
constexpr double kHessianShift = 0.05;  // in K

// Chains of each width (index 1 to kMaxChain) in the factor of `lower`, after checking that
// ChainedLdltSolve solves as Eigen does with it.
std::array<int, ChainedLdltSolve::kMaxChain + 1> expect_same_solves(
    const Eigen::SparseMatrix<double>& lower) {
  std::array<int, ChainedLdltSolve::kMaxChain + 1> widths{};
  SparseLdlt factor;
  factor.compute(lower);
  EXPECT_EQ(factor.info(), Eigen::Success);
  ChainedLdltSolve chained;
  chained.prepare(factor);
  const auto& start = chained.chain_start();
  EXPECT_EQ(start.front(), 0);
  EXPECT_EQ(start.back(), lower.cols());
  for (std::size_t c = 0; c + 1 < start.size(); ++c) {
    const int width = start[c + 1] - start[c];
    EXPECT_GE(width, 1);
    EXPECT_LE(width, ChainedLdltSolve::kMaxChain);
    if (width >= 1 && width <= ChainedLdltSolve::kMaxChain) ++widths[width];
  }
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 3; ++trial) {
    Eigen::VectorXd b(lower.cols());
    for (Eigen::Index i = 0; i < b.size(); ++i) b[i] = normal(rng);
    const Eigen::VectorXd expected = factor.solve(b);
    Eigen::VectorXd x;
    chained.solve(factor, b, x);
    EXPECT_EQ(x.size(), b.size());
    if (x.size() != b.size()) break;
    EXPECT_LE((x - expected).norm(), kSameSolveTol * expected.norm());
  }
  return widths;
}

template <typename T>
class ChainedLdlt : public ::testing::Test {};
TYPED_TEST_SUITE(ChainedLdlt, Dims);

TYPED_TEST(ChainedLdlt, SolvesAsEigenOnTheHessianOfAJammedPacking) {
  constexpr int D = TypeParam::value;
  const Configuration<D> c = testing::jammed<D>(D == 2 ? 256 : 128, 0.05, 3);
  System<D> s = testing::system_of(c);
  s.evaluate_forces();
  ContactHessian<D> hessian;
  hessian.assemble(s.config, s.list, testing::kTestStiffness, kHessianShift,
                   /*stabilize_rattlers=*/true);
  const auto widths = expect_same_solves(hessian.lower());
  // A particle's D coordinates share their contacts, so nearly every column is in a chain
  // (measured: 98% in 2D, all in 3D; the 90% asked leaves room for other packings). In 2D a chain
  // may also run into the next particle's coordinates (width 3).
  const int columns = static_cast<int>(hessian.lower().cols());
  EXPECT_GE(2 * widths[2] + 3 * widths[3], 0.9 * columns);
  EXPECT_GT(widths[D], 0);
}

TEST(ChainedLdltRandom, SolvesAsEigenWithoutBlockStructure) {
  // A = B B^T + n I with B sparse at random: no two columns share a pattern by construction, so
  // (almost) every chain is one column.
  constexpr int n = 300;
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::normal_distribution<double> normal;
  std::vector<Eigen::Triplet<double>> t;
  for (int k = 0; k < 4 * n; ++k) t.emplace_back(pick(rng), pick(rng), normal(rng));
  Eigen::SparseMatrix<double> b(n, n);
  b.setFromTriplets(t.begin(), t.end());
  Eigen::SparseMatrix<double> identity(n, n);
  identity.setIdentity();
  const Eigen::SparseMatrix<double> a =
      Eigen::SparseMatrix<double>(b * b.transpose()) + static_cast<double>(n) * identity;
  const Eigen::SparseMatrix<double> lower = a.triangularView<Eigen::Lower>();
  const auto widths = expect_same_solves(lower);
  // Single columns in the sparse part of the factor; its dense tail forms chains of every width.
  EXPECT_GT(widths[1], 0);
}

}  // namespace
}  // namespace sim
