// LowRankUpdate: the Woodbury correction of a kept factorisation solves with M + W S W^T, and
// refuses a correction that is not positive definite or whose columns are dependent.

#include "sim/dynamics/low_rank_update.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <random>
#include <vector>

namespace sim {
namespace {

// Backward error ||A x - b|| / (||A|| ||x||) of a solve: a few eps times the growth of the
// Woodbury terms (|C^-1| |Z|^2 / |M^-1|, at most ~1e2 for the matrices below) for a correct
// solve; a wrong sign or a missing term gives O(1).
constexpr double kBackwardErrorTol = 1e-12;

// A path graph Laplacian plus `diagonal` I: sparse, symmetric positive definite.
Eigen::MatrixXd path_matrix(int n, double diagonal) {
  Eigen::MatrixXd a = diagonal * Eigen::MatrixXd::Identity(n, n);
  for (int i = 0; i + 1 < n; ++i) {
    a(i, i) += 1.0;
    a(i + 1, i + 1) += 1.0;
    a(i, i + 1) -= 1.0;
    a(i + 1, i) -= 1.0;
  }
  return a;
}

// A kept factorisation of a sparse symmetric positive-definite M, and M to check against.
struct Kept {
  Eigen::SparseMatrix<double> lower;
  Eigen::MatrixXd dense;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> factor;

  explicit Kept(Eigen::MatrixXd a) : dense(std::move(a)) {
    const Eigen::SparseMatrix<double> full = dense.sparseView();
    lower = full.triangularView<Eigen::Lower>();
    factor.compute(lower);
  }

  LowRankUpdate::Column column(std::uint64_t tag, double sign,
                               std::vector<std::pair<int, double>> entry) {
    LowRankUpdate::Column c;
    c.tag = tag;
    c.sign = sign;
    c.entry = std::move(entry);
    Eigen::VectorXd w = Eigen::VectorXd::Zero(dense.rows());
    for (const auto& [row, v] : c.entry) w[row] = v;
    c.z = factor.solve(w);
    return c;
  }

  // M + W S W^T for the columns of u.
  Eigen::MatrixXd corrected(const LowRankUpdate& u) const {
    Eigen::MatrixXd a = dense;
    for (const auto& c : u.columns()) {
      Eigen::VectorXd w = Eigen::VectorXd::Zero(dense.rows());
      for (const auto& [row, v] : c.entry) w[row] = v;
      a += c.sign * w * w.transpose();
    }
    return a;
  }

  double backward_error(LowRankUpdate& u, const Eigen::VectorXd& b) {
    Eigen::VectorXd x = factor.solve(b);
    u.correct(x);
    const Eigen::MatrixXd a = corrected(u);
    return (a * x - b).norm() / (a.norm() * x.norm());
  }
};

Eigen::VectorXd random_vector(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g;
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = g(rng);
  return v;
}

TEST(LowRankUpdate, SolvesWithTheCorrectedMatrix) {
  const int n = 40;
  Kept m(path_matrix(n, 0.5));
  LowRankUpdate u;
  // Two contacts made (+), one broken (-): coupling terms like a contact's (e_p - e_q) n.
  u.add(m.column(1, 1.0, {{3, 0.8}, {17, -0.8}}));
  u.add(m.column(2, 1.0, {{10, 1.1}, {11, -1.1}, {25, 0.3}}));
  u.add(m.column(3, -1.0, {{20, 0.6}, {21, -0.6}}));
  ASSERT_TRUE(u.refresh());
  EXPECT_LT(m.backward_error(u, random_vector(n, 1)), kBackwardErrorTol);
  // Without the correction the solve is M's, far from the corrected matrix's.
  LowRankUpdate none;
  Eigen::VectorXd x;
  const Eigen::VectorXd b = random_vector(n, 2);
  x = m.factor.solve(b);
  const Eigen::MatrixXd a = m.corrected(u);
  EXPECT_GT((a * x - b).norm() / (a.norm() * x.norm()), 1e3 * kBackwardErrorTol);

  // Dropping a column leaves the solve of the matrix with the others.
  EXPECT_TRUE(u.retain([](std::uint64_t tag) { return tag != 2; }));
  EXPECT_EQ(u.size(), 2);
  ASSERT_TRUE(u.refresh());
  EXPECT_LT(m.backward_error(u, random_vector(n, 3)), kBackwardErrorTol);
  EXPECT_FALSE(u.retain([](std::uint64_t) { return true; }));

  // Nine columns: two passes of four over x and one column left over.
  for (int c = 0; c < 7; ++c) {
    const int p = 2 + 5 * c;
    u.add(m.column(10 + c, c % 3 == 2 ? -1.0 : 1.0, {{p, 0.4 + 0.1 * c}, {p + 2, -0.5}}));
  }
  EXPECT_EQ(u.size(), 9);
  ASSERT_TRUE(u.refresh());
  EXPECT_LT(m.backward_error(u, random_vector(n, 4)), kBackwardErrorTol);
}

TEST(LowRankUpdate, RefusesACorrectionThatIsNotPositiveDefinite) {
  const int n = 20;
  Kept m(path_matrix(n, 0.5));
  LowRankUpdate u;
  // Subtracting 4 M_55 along e_5 leaves a negative eigenvalue.
  u.add(m.column(1, -1.0, {{5, 2.0 * std::sqrt(m.dense(5, 5))}}));
  EXPECT_FALSE(u.refresh());
  EXPECT_FALSE(u.ready());
  // A refused correction stays unusable until a refresh succeeds, whatever came before: the
  // factors of an earlier accepted correction (here of a different size) must not be applied.
  u.clear();
  u.add(m.column(1, 1.0, {{3, 1.0}}));
  u.add(m.column(2, 1.0, {{9, 1.0}}));
  ASSERT_TRUE(u.refresh());
  ASSERT_TRUE(u.ready());
  u.add(m.column(3, -1.0, {{5, 2.0 * std::sqrt(m.dense(5, 5))}}));
  EXPECT_FALSE(u.refresh());
  EXPECT_FALSE(u.ready());
  // The same column added is fine.
  u.clear();
  EXPECT_TRUE(u.ready());
  u.add(m.column(1, 1.0, {{5, 2.0 * std::sqrt(m.dense(5, 5))}}));
  EXPECT_FALSE(u.ready());
  EXPECT_TRUE(u.refresh());
  EXPECT_TRUE(u.ready());
}

TEST(LowRankUpdate, RefusesASingularCorrection) {
  const int n = 20;
  Kept m(path_matrix(n, 0.5));
  // M - w w^T with w = e / sqrt(e^T M^-1 e) is singular (C = 0 up to round-off).
  Eigen::VectorXd e = Eigen::VectorXd::Zero(n);
  e[7] = 1.0;
  e[8] = -0.5;
  Eigen::VectorXd z;
  z = m.factor.solve(e);
  const double scale = 1.0 / std::sqrt(e.dot(z));
  LowRankUpdate u;
  u.add(m.column(1, -1.0, {{7, scale}, {8, -0.5 * scale}}));
  EXPECT_FALSE(u.refresh());
  // A little less of it is positive definite, and taken.
  u.clear();
  u.add(m.column(1, -1.0, {{7, 0.99 * scale}, {8, -0.495 * scale}}));
  EXPECT_TRUE(u.refresh());
  EXPECT_LT(m.backward_error(u, random_vector(n, 5)), kBackwardErrorTol);
}

// The scale of a rattler: dof 0 held only by a shift of 1e-10 (a contact made there has
// w^T M^-1 w ~ 1e10), and dof n-1 held by one stiffness that a broken contact removes (C ~ -1e-10
// before scaling). Both are exact and the correction must take them.
TEST(LowRankUpdate, TakesCorrectionsAtTheScaleOfTheShift) {
  const int n = 20;
  constexpr double kShift = 1e-10;
  // Detach dof 0 from the path and give dof n-1 a stiffness of its own only.
  const Eigen::MatrixXd path = path_matrix(n, 0.5);
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(n, n);
  dense.block(1, 1, n - 2, n - 2) = path.block(1, 1, n - 2, n - 2);
  dense(0, 0) = kShift;
  dense(n - 1, n - 1) = 1.0 + kShift;
  Kept m(dense);
  ASSERT_EQ(m.factor.info(), Eigen::Success);

  LowRankUpdate u;
  u.add(m.column(1, 1.0, {{0, 1.0}, {1, -1.0}}));  // a contact made with the rattler
  u.add(m.column(2, -1.0, {{n - 1, 1.0}}));        // the only stiffness of dof n-1 removed
  ASSERT_TRUE(u.refresh());
  // With dof n - 1 now held by the shift alone, the corrected matrix has condition ~ 1e10: its
  // backward error stays at round-off.
  EXPECT_LT(m.backward_error(u, random_vector(n, 4)), kBackwardErrorTol);
}

}  // namespace
}  // namespace sim
