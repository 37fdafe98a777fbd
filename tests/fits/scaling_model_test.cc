#include "fits/scaling_model.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

namespace fits {
namespace {

// Autodiff against central differences, step 1e-6 (relative): truncation O(h^2) ~ 1e-12 and
// rounding ~ 1e-16 / h = 1e-10, far below the 1e-6 relative agreement asked for.
//
// NOTE: ceres::GradientChecker would do this, but its ProbeResults hold Eigen matrices
// allocated inside the prebuilt libceres; under AddressSanitizer Eigen in this translation unit
// switches to its own aligned allocator (it disables the glibc-malloc shortcut when
// __SANITIZE_ADDRESS__ is defined) and frees them with the wrong scheme. Evaluate() with plain
// arrays has no such crossing.
constexpr double kGradientPrecision = 1e-6;
constexpr double kStep = 1e-6;

FitPoint point(double u, double log_l, double log_l_min, double value, double se) {
  FitPoint p;
  p.u = u;
  p.log_l = log_l;
  p.log_l_min = log_l_min;
  p.value = value;
  p.inv_se = 1.0 / se;
  return p;
}

bool check_gradient(const ceres::CostFunction& cost, const std::vector<double*>& blocks) {
  const int n_residuals = cost.num_residuals();
  const std::vector<int32_t>& sizes = cost.parameter_block_sizes();
  std::vector<std::vector<double>> jacobians(sizes.size());
  std::vector<double*> jacobian_pointers;
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    jacobians[b].assign(static_cast<std::size_t>(n_residuals * sizes[b]), 0.0);
    jacobian_pointers.push_back(jacobians[b].data());
  }
  std::vector<double> residuals(static_cast<std::size_t>(n_residuals));
  if (!cost.Evaluate(blocks.data(), residuals.data(), jacobian_pointers.data())) {
    ADD_FAILURE() << "evaluation failed";
    return false;
  }
  bool ok = true;
  std::vector<double> plus(residuals.size());
  std::vector<double> minus(residuals.size());
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    for (int k = 0; k < sizes[b]; ++k) {
      double& x = blocks[b][k];
      const double original = x;
      const double h = kStep * std::max(1.0, std::fabs(original));
      x = original + h;
      cost.Evaluate(blocks.data(), plus.data(), nullptr);
      x = original - h;
      cost.Evaluate(blocks.data(), minus.data(), nullptr);
      x = original;
      for (int r = 0; r < n_residuals; ++r) {
        const std::size_t i = static_cast<std::size_t>(r);
        const double numeric = (plus[i] - minus[i]) / (2.0 * h);
        const double analytic = jacobians[b][static_cast<std::size_t>(r * sizes[b] + k)];
        const double scale = std::max({1.0, std::fabs(numeric), std::fabs(analytic)});
        if (!(std::fabs(numeric - analytic) <= kGradientPrecision * scale)) {
          ADD_FAILURE() << "block " << b << " parameter " << k << ": autodiff " << analytic
                        << ", central difference " << numeric;
          ok = false;
        }
      }
    }
  }
  return ok;
}

TEST(ScalingModelTest, FractionMatchesTheFormula) {
  const FitPoint p = point(0.7, 0.4, 0.9, 0.3, 0.01);
  double m[1] = {0.2};
  double nu[1] = {1.1};
  double shape[4] = {0.1, 0.8, 0.05, 0.02};
  double corrections[2] = {0.3, -0.2};
  double omega[1] = {1.3};
  double residual = 0.0;
  ASSERT_TRUE(FractionAboveResidual<4>(&p)(m, nu, shape, corrections, omega, &residual));
  const double x = (0.7 - 0.2) * std::exp(0.4 / 1.1);
  const double lambda = std::exp(-1.3 * 0.9);
  const double xe = x * (1.0 - 0.2 * lambda) + 0.3 * lambda;
  const double f = 0.5 * std::erfc(0.1 + 0.8 * xe + 0.05 * xe * xe + 0.02 * xe * xe * xe);
  EXPECT_NEAR(residual, (f - 0.3) / 0.01, 1e-12);
}

TEST(ScalingModelTest, StrainMatchesTheFormula) {
  const FitPoint p = point(-0.4, -0.6, 0.2, 0.02, 0.001);
  double m[1] = {0.1};
  double nu[1] = {1.8};
  double beta[1] = {0.25};
  double shape[3] = {-3.0, 0.5, 0.05};
  double corrections[3] = {0.1, 0.2, 0.3};
  double omega[1] = {0.8};
  double residual = 0.0;
  ASSERT_TRUE(StrainResidual<3>(&p)(m, nu, beta, shape, corrections, omega, &residual));
  const double x = (-0.4 - 0.1) * std::exp(-0.6 / 1.8);
  const double lambda = std::exp(-0.8 * 0.2);
  const double xe = x * (1.0 + 0.2 * lambda) + 0.1 * lambda;
  const double g = std::exp(0.25 * -0.6 - 3.0 + 0.5 * xe + 0.05 * xe * xe + 0.3 * lambda);
  EXPECT_NEAR(residual, (g - 0.02) / 0.001, 1e-10);
}

TEST(ScalingModelTest, AutodiffJacobiansMatchFiniteDifferences) {
  const FitPoint f_point = point(0.3, 0.5, 0.7, 0.4, 0.02);
  std::unique_ptr<ceres::CostFunction> f_cost(make_fraction_cost(4, &f_point));
  double m[1] = {-0.1};
  double nu[1] = {1.05};
  double shape[4] = {0.2, 0.7, 0.04, 0.02};
  double corrections[3] = {0.2, 0.3, 0.1};
  double omega[1] = {1.1};
  EXPECT_TRUE(check_gradient(*f_cost, {m, nu, shape, corrections, omega}));

  const FitPoint s_point = point(0.3, 0.5, 0.7, 0.05, 0.002);
  std::unique_ptr<ceres::CostFunction> s_cost(make_strain_cost(4, &s_point));
  double beta[1] = {-1.05};
  double s_shape[4] = {-1.7, 0.8, 0.08, 0.01};
  EXPECT_TRUE(check_gradient(*s_cost, {m, nu, beta, s_shape, corrections, omega}));
}

TEST(ScalingModelTest, BatchEqualsPointByPoint) {
  std::vector<FitPoint> points;
  for (int i = 0; i < 7; ++i)
    points.push_back(point(-1.0 + 0.3 * i, 0.2 * i - 0.5, 0.1 * i, 0.5, 0.05));
  std::unique_ptr<ceres::CostFunction> batch(make_fraction_cost(3, points.data(), 7));
  double m[1] = {0.1};
  double nu[1] = {1.2};
  double shape[3] = {0.0, 0.7, 0.1};
  double corrections[2] = {0.1, 0.1};
  double omega[1] = {1.0};
  const double* blocks[] = {m, nu, shape, corrections, omega};
  std::vector<double> residuals(7);
  ASSERT_TRUE(batch->Evaluate(blocks, residuals.data(), nullptr));
  for (int i = 0; i < 7; ++i) {
    double r = 0.0;
    const FractionAboveResidual<3> single(&points[static_cast<std::size_t>(i)]);
    single(m, nu, shape, corrections, omega, &r);
    EXPECT_EQ(residuals[static_cast<std::size_t>(i)], r);
  }
}

// The G form is smooth through mu = mu_c: the residual and its derivative in m are continuous
// as the data point crosses mu_c (the two-branch form has |mu - mu_c|^(-beta) there).
TEST(ScalingModelTest, StrainIsSmoothThroughTheCriticalPoint) {
  double nu[1] = {1.1};
  double beta[1] = {-1.05};
  double shape[4] = {-1.7, 0.8, 0.08, 0.0};
  double corrections[3] = {0.0, 0.0, 0.0};
  double omega[1] = {1.0};
  const FitPoint p = point(0.0, 0.3, 0.0, 0.05, 0.001);
  std::unique_ptr<ceres::CostFunction> cost(make_strain_cost(4, &p));
  double previous_derivative = NAN;
  for (const double m0 : {-1e-9, 0.0, 1e-9}) {
    double m[1] = {m0};
    const double* blocks[] = {m, nu, beta, shape, corrections, omega};
    double residual = 0.0;
    double dm = 0.0;
    double* jacobians[] = {&dm, nullptr, nullptr, nullptr, nullptr, nullptr};
    ASSERT_TRUE(cost->Evaluate(blocks, &residual, jacobians));
    EXPECT_TRUE(std::isfinite(residual));
    EXPECT_TRUE(std::isfinite(dm));
    if (std::isfinite(previous_derivative)) {
      EXPECT_NEAR(dm, previous_derivative, 1e-6 * std::fabs(dm));
    }
    previous_derivative = dm;
  }
}

TEST(ScalingModelTest, ExtremeArgumentsStayFiniteOrFailCleanly) {
  // F saturates to 0 or 1 without NaN however far out x is.
  for (const double u : {-1e6, -50.0, 50.0, 1e6}) {
    const FitPoint p = point(u, 1.0, 1.0, 0.5, 0.01);
    double m[1] = {0.0};
    double nu[1] = {0.2};
    double shape[4] = {0.0, 1.0, 0.0, 0.1};
    double corrections[2] = {0.0, 0.0};
    double omega[1] = {1.0};
    double residual = 0.0;
    EXPECT_TRUE(FractionAboveResidual<4>(&p)(m, nu, shape, corrections, omega, &residual));
    EXPECT_TRUE(std::isfinite(residual));
  }
  // A strain model that would overflow reports failure (Ceres rejects the step).
  const FitPoint p = point(1e3, 1.0, 0.0, 0.05, 0.01);
  double m[1] = {0.0};
  double nu[1] = {0.2};
  double beta[1] = {0.0};
  double shape[2] = {0.0, 1.0};
  double corrections[3] = {0.0, 0.0, 0.0};
  double omega[1] = {1.0};
  double residual = 0.0;
  EXPECT_FALSE(StrainResidual<2>(&p)(m, nu, beta, shape, corrections, omega, &residual));
}

TEST(ScalingModelTest, DoubleEvaluatorsAgreeWithFunctors) {
  ModelCoefficients c;
  c.m = 0.1;
  c.nu = 1.2;
  c.beta_over_nu = -0.5;
  c.terms = 3;
  c.shape = {0.1, 0.9, 0.05, 0, 0, 0};
  c.corrections = {0.1, 0.2, 0.3};
  c.omega = 0.9;
  const FitPoint p = point(0.4, 0.3, 0.6, 0.0, 1.0);
  double residual = 0.0;
  double nu[1] = {c.nu};
  double m[1] = {c.m};
  double omega[1] = {c.omega};
  const FractionAboveResidual<3> fraction(&p);
  fraction(m, nu, c.shape.data(), c.corrections.data(), omega, &residual);
  EXPECT_NEAR(fraction_model(c, p), residual, 1e-14);
  double beta[1] = {c.beta_over_nu};
  const StrainResidual<3> strain(&p);
  strain(m, nu, beta, c.shape.data(), c.corrections.data(), omega, &residual);
  EXPECT_NEAR(strain_model(c, p), residual, 1e-12);
}

}  // namespace
}  // namespace fits
