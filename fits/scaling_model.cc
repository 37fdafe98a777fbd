#include "fits/scaling_model.h"

#include <stdexcept>
#include <string>

namespace fits {
namespace {

template <int kTerms>
ceres::CostFunction* fraction_cost(const FitPoint* points, int n) {
  using Batch = BatchResidual<FractionAboveResidual<kTerms>>;
  return new ceres::AutoDiffCostFunction<Batch, ceres::DYNAMIC, 1, 1, kTerms, kFractionCorrections,
                                         1>(new Batch(points, n), n);
}

template <int kTerms>
ceres::CostFunction* strain_cost(const FitPoint* points, int n) {
  using Batch = BatchResidual<StrainResidual<kTerms>>;
  return new ceres::AutoDiffCostFunction<Batch, ceres::DYNAMIC, 1, 1, 1, kTerms, kStrainCorrections,
                                         1>(new Batch(points, n), n);
}

[[noreturn]] void bad_terms(int terms) {
  throw std::invalid_argument("shape polynomial needs 1 to " + std::to_string(kMaxShapeTerms) +
                              " coefficients, not " + std::to_string(terms));
}

double lambda_of(const ModelCoefficients& c, const FitPoint& p) {
  return std::exp(-c.omega * p.log_l_min);
}

}  // namespace

ceres::CostFunction* make_fraction_cost(int terms, const FitPoint* points, int n) {
  switch (terms) {
    case 1:
      return fraction_cost<1>(points, n);
    case 2:
      return fraction_cost<2>(points, n);
    case 3:
      return fraction_cost<3>(points, n);
    case 4:
      return fraction_cost<4>(points, n);
    case 5:
      return fraction_cost<5>(points, n);
    case 6:
      return fraction_cost<6>(points, n);
    default:
      bad_terms(terms);
  }
}

ceres::CostFunction* make_strain_cost(int terms, const FitPoint* points, int n) {
  switch (terms) {
    case 1:
      return strain_cost<1>(points, n);
    case 2:
      return strain_cost<2>(points, n);
    case 3:
      return strain_cost<3>(points, n);
    case 4:
      return strain_cost<4>(points, n);
    case 5:
      return strain_cost<5>(points, n);
    case 6:
      return strain_cost<6>(points, n);
    default:
      bad_terms(terms);
  }
}

double scaled_x(const ModelCoefficients& c, const FitPoint& p) {
  const double x = (p.u - c.m) * std::exp(p.log_l / c.nu);
  const double lambda = lambda_of(c, p);
  return x * (1.0 + c.corrections[1] * lambda) + c.corrections[0] * lambda;
}

double fraction_model(const ModelCoefficients& c, const FitPoint& p) {
  return 0.5 * std::erfc(polynomial(c.shape.data(), c.terms, scaled_x(c, p)));
}

double strain_model(const ModelCoefficients& c, const FitPoint& p) {
  return std::exp(c.beta_over_nu * p.log_l + polynomial(c.shape.data(), c.terms, scaled_x(c, p)) +
                  c.corrections[2] * lambda_of(c, p));
}

}  // namespace fits
