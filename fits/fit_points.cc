#include "fits/fit_points.h"

#include <Eigen/Dense>
#include <algorithm>
#include <boost/math/special_functions/erf.hpp>
#include <cmath>
#include <set>

namespace fits {
namespace {

constexpr double kProbitMin = 0.02;  // F rows used for the linear start of the F shape
constexpr double kProbitMax = 0.98;

}  // namespace

double LinearFit::chi2_per_dof() const {
  const int dof = n_points - n_parameters;
  return ok && dof > 0 ? chi2 / static_cast<double>(dof) : INFINITY;
}

double smallest_size(const PreparedGroup& group, const WindowSpec& window) {
  double smallest = 0.0;
  for (int o = 0; o < kNumObservables; ++o) {
    if (!window.observables[static_cast<std::size_t>(o)]) continue;
    for (const PreparedRow& row : group.rows[static_cast<std::size_t>(o)]) {
      if (!row.usable || row.N < window.n_min) continue;
      if (smallest == 0.0 || row.L < smallest) smallest = row.L;
    }
  }
  return smallest;
}

std::vector<FitPoint> select_points(const PreparedGroup& group, const ScaledAxes& axes,
                                    const WindowSpec& window, const ParameterState& state) {
  std::vector<FitPoint> points;
  const double l_min = smallest_size(group, window);
  if (l_min <= 0.0) return points;
  for (int o = 0; o < kNumObservables; ++o) {
    if (!window.observables[static_cast<std::size_t>(o)]) continue;
    const double nu = state.nu_of(o);
    const auto& rows = group.rows[static_cast<std::size_t>(o)];
    for (std::size_t r = 0; r < rows.size(); ++r) {
      const PreparedRow& row = rows[r];
      if (!row.usable || row.N < window.n_min) continue;
      FitPoint p;
      p.u = axes.scaled_mu(row.mu);
      p.log_l = std::log(row.L / axes.L_ref);
      p.log_l_min = std::log(row.L / l_min);
      const double x = (p.u - state.m[0]) * std::exp(p.log_l / nu);
      if (!(std::fabs(x) <= window.x_window)) continue;
      p.value = row.value;
      p.inv_se = 1.0 / row.se;
      p.observable = o;
      p.row = static_cast<int>(r);
      points.push_back(p);
    }
  }
  return points;
}

int count_sizes(std::span<const FitPoint> points, int observable) {
  std::set<double> sizes;
  for (const FitPoint& p : points) {
    if (observable < 0 || p.observable == observable) sizes.insert(p.log_l);
  }
  return static_cast<int>(sizes.size());
}

LinearFit linear_shape_fit(std::span<const FitPoint> points, int observable, int terms,
                           bool with_beta, const Bounds& bounds, ParameterState& state) {
  LinearFit fit;
  const bool is_f = observable == index_of(Observable::kF);
  std::vector<const FitPoint*> used;
  std::vector<double> targets;
  std::vector<double> weights;
  for (const FitPoint& p : points) {
    if (p.observable != observable || !(p.inv_se > 0.0)) continue;
    if (is_f) {
      if (!(p.value >= kProbitMin && p.value <= kProbitMax)) continue;
      const double z = boost::math::erfc_inv(2.0 * p.value);
      used.push_back(&p);
      targets.push_back(z);
      weights.push_back(p.inv_se * std::exp(-z * z) / std::sqrt(M_PI));
    } else {
      if (!(p.value > 0.0)) continue;
      used.push_back(&p);
      targets.push_back(std::log(p.value));
      weights.push_back(p.inv_se * p.value);
    }
  }
  auto& shape = state.shape[static_cast<std::size_t>(observable)];
  const int n = static_cast<int>(used.size());
  fit.n_points = n;
  {
    std::set<double> sizes;
    for (const FitPoint* p : used) sizes.insert(p->log_l);
    fit.n_sizes = static_cast<int>(sizes.size());
  }
  const bool beta = with_beta && fit.n_sizes >= 2;
  int fitted_terms = std::min(terms, n - (beta ? 1 : 0) - 1);
  if (fitted_terms < 1) {
    // Not enough points: a neutral shape (F: a Gaussian of unit width centred on mu_c).
    shape.fill(0.0);
    if (is_f) shape[1] = terms > 1 ? 1.0 : 0.0;
    return fit;
  }
  const int columns = fitted_terms + (beta ? 1 : 0);
  fit.n_parameters = columns;
  Eigen::MatrixXd a(n, columns);
  Eigen::VectorXd b(n);
  const double nu = state.nu_of(observable);
  for (int i = 0; i < n; ++i) {
    const FitPoint& p = *used[static_cast<std::size_t>(i)];
    const double x = (p.u - state.m[0]) * std::exp(p.log_l / nu);
    double power = 1.0;
    for (int k = 0; k < fitted_terms; ++k) {
      a(i, k) = weights[static_cast<std::size_t>(i)] * power;
      power *= x;
    }
    if (beta) a(i, fitted_terms) = weights[static_cast<std::size_t>(i)] * p.log_l;
    b(i) = weights[static_cast<std::size_t>(i)] * targets[static_cast<std::size_t>(i)];
  }
  const Eigen::VectorXd solution = a.colPivHouseholderQr().solve(b);
  if (!solution.allFinite()) return fit;
  shape.fill(0.0);
  for (int k = 0; k < fitted_terms; ++k) shape[static_cast<std::size_t>(k)] = solution(k);
  if (beta) {
    const double value =
        std::clamp(solution(fitted_terms), bounds.beta_over_nu_min, bounds.beta_over_nu_max);
    if (observable == index_of(Observable::kGammaMs)) {
      state.beta_ms_over_nu_ms[0] = value;
    } else {
      state.beta_over_nu[0] = value;
    }
  }
  fit.chi2 = (a * solution - b).squaredNorm();
  fit.ok = true;
  return fit;
}

}  // namespace fits
