#include "sim/dynamics/low_rank_update.h"

#include <Eigen/Eigenvalues>
#include <cassert>
#include <cmath>

namespace sim {

namespace {

// w . v for a sparse w.
double sparse_dot(const std::vector<std::pair<int, double>>& w, const Eigen::VectorXd& v) {
  double s = 0.0;
  for (const auto& [row, value] : w) s += value * v[row];
  return s;
}

// The scaled C is accepted when its smallest eigenvalue (in magnitude) is above this times its
// largest; below, the columns are dependent to working precision and the correction would
// amplify round-off.
constexpr double kMinEigenvalueRatio = 1e-12;
// Round-off of C's entries relative to the terms they are sums of (sums of a few products of
// order one: ~1e-16; 1e-12 leaves a margin, and stays far below the smallest meaningful C_kk,
// -shift / K ~ -1e-10 for a pair broken that leaves a particle held by the shift alone).
constexpr double kRoundoff = 1e-12;

}  // namespace

bool LowRankUpdate::refresh() {
  ready_ = false;
  const int k = size();
  if (k == 0) {
    ready_ = true;
    return true;
  }
  Eigen::MatrixXd c(k, k);
  for (int a = 0; a < k; ++a) {
    for (int b = 0; b < k; ++b) c(a, b) = sparse_dot(columns_[a].entry, columns_[b].z);
    c(a, a) += columns_[a].sign;
  }
  scale_.resize(k);
  int negative_signs = 0;
  for (int a = 0; a < k; ++a) {
    const double d = std::abs(c(a, a));
    // C_kk = s_k + w_k^T M^-1 w_k: zero to round-off means M + s_k w_k w_k^T is singular.
    if (!(d > kRoundoff * (1.0 + std::abs(c(a, a) - columns_[a].sign))) || !std::isfinite(d)) {
      return false;
    }
    scale_[a] = 1.0 / std::sqrt(d);
    negative_signs += columns_[a].sign < 0.0;
  }
  // W^T M^-1 W is symmetric; round-off in its two triangles is not.
  Eigen::MatrixXd scaled(k, k);
  for (int a = 0; a < k; ++a) {
    for (int b = 0; b < k; ++b) scaled(a, b) = 0.5 * (c(a, b) + c(b, a)) * scale_[a] * scale_[b];
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(scaled);
  if (eigen.info() != Eigen::Success) return false;
  const Eigen::VectorXd& lambda = eigen.eigenvalues();
  const double largest = lambda.cwiseAbs().maxCoeff();
  int negative = 0;
  for (int a = 0; a < k; ++a) {
    if (!(std::abs(lambda[a]) > kMinEigenvalueRatio * largest)) return false;
    negative += lambda[a] < 0.0;
  }
  if (negative != negative_signs) return false;
  vectors_ = eigen.eigenvectors();
  inverse_values_ = lambda.cwiseInverse();
  ready_ = true;
  return true;
}

void LowRankUpdate::correct(Eigen::VectorXd& x) {
  assert(ready_);
  const int k = size();
  if (k == 0) return;
  // u = C^-1 Z^T b = S~ V diag(1 / lambda) V^T S~ Z^T b, S~ = diag(scale_), with
  // Z^T b = W^T M^-1 b = W^T x (M symmetric): sparse dots instead of dense ones.
  t_.resize(k);
  for (int a = 0; a < k; ++a) t_[a] = scale_[a] * sparse_dot(columns_[a].entry, x);
  t_ = vectors_ * inverse_values_.cwiseProduct(vectors_.transpose() * t_);
  for (int a = 0; a < k; ++a) t_[a] *= scale_[a];
  // x -= Z u, four columns per pass over x.
  const Eigen::Index n = x.size();
  double* const y = x.data();
  int a = 0;
  for (; a + 4 <= k; a += 4) {
    const double* z0 = columns_[a].z.data();
    const double* z1 = columns_[a + 1].z.data();
    const double* z2 = columns_[a + 2].z.data();
    const double* z3 = columns_[a + 3].z.data();
    const double u0 = t_[a];
    const double u1 = t_[a + 1];
    const double u2 = t_[a + 2];
    const double u3 = t_[a + 3];
    for (Eigen::Index i = 0; i < n; ++i) {
      y[i] -= (u0 * z0[i] + u1 * z1[i]) + (u2 * z2[i] + u3 * z3[i]);
    }
  }
  for (; a < k; ++a) x.noalias() -= t_[a] * columns_[a].z;
}

}  // namespace sim
