// Scaling models of Thompson and Clark, Eqs. (2)-(4), as Ceres cost functors (autodiff), with
// the corrections to scaling of Vagberg, Olsson and Teitel (PRE 95, 052903, 2017).
//
// Every model is written in one scaled variable, fixed per (d, p~) group before any fit:
//   x = (mu - mu_c) (L / L_ref)^(1/nu) / w,
// with L_ref the geometric mean of the group's sizes and w the width of the F transition at
// L_ref (ScaledAxes). This is the paper's (mu - mu_c) L^(1/nu) up to the constant factor
// L_ref^(-1/nu) / w, chosen so that the data lie at |x| of order one and every shape parameter
// is O(1) (well-conditioned Jacobians, one meaning for the |x| window). mu_c itself enters as
// m = (mu_c - mu_c0) / w, also O(1).
//
// Corrections to scaling, leading order, one L^(-omega) term per observable:
//   lambda = (L / L_min)^(-omega)                  (L_min: smallest size in the fit; lambda <= 1)
//   x_eff  = x (1 + c_w lambda) + c_s lambda       (width and shift corrections)
// To first order this is the additive L^(-omega) g(x) term of Vagberg et al. with
// g(x) = (c_s + c_w x) f'(x): a size-dependent shift of mu_c and width of the transition. Written
// inside f it keeps F in [0, 1]. The strain models add an amplitude correction c_a lambda.
// Without corrections c_s = c_w = c_a = 0 and lambda drops out.
//
// Not here: which points enter a fit, starting values, bounds or solving (collapse_fit.h).
#pragma once

#include <ceres/ceres.h>

#include <array>
#include <cmath>
#include <tuple>
#include <utility>

namespace fits {

// Shape polynomials have 1 to kMaxShapeTerms coefficients (degree 0 to 5).
inline constexpr int kMaxShapeTerms = 6;
inline constexpr int kFractionCorrections = 2;  // c_s, c_w
inline constexpr int kStrainCorrections = 3;    // c_s, c_w, c_a

// Constants of a group's scaled variable (see the header comment). Units: mu_c0 and w in units
// of mu (dimensionless stress ratio), L_ref in units of the small diameter (L = N^(1/d)).
struct ScaledAxes {
  double mu_c0 = 0.0;
  double mu_width = 1.0;
  double L_ref = 1.0;

  double scaled_mu(double mu) const { return (mu - mu_c0) / mu_width; }
  double mu_c_of(double m) const { return mu_c0 + mu_width * m; }
};

// One data point as the functors see it. The bootstrap changes value and inv_se in place.
struct FitPoint {
  double u = 0.0;          // (mu - mu_c0) / w
  double log_l = 0.0;      // log(L / L_ref)
  double log_l_min = 0.0;  // log(L / L_min) >= 0
  double value = 0.0;      // F, or the mean strain
  double inv_se = 0.0;     // 1 / standard error; 0 removes the point from the cost
  int observable = 0;      // index_of(Observable)
  int row = 0;             // row in the prepared group
};

// Horner evaluation of sum_k c[k] x^k, k < terms.
template <typename T>
T polynomial(const T* c, int terms, const T& x) {
  T value = c[terms - 1];
  for (int k = terms - 2; k >= 0; --k) value = value * x + c[k];
  return value;
}

// F, Eq. (2), with the scaling function
//   f(x) = (1/2) erfc(P(x_eff)),   P(x) = sum_{k<kTerms} c_k x^k,
// residual (f - F) / se.
//
// NOTE: why erfc of a polynomial. f must fall from 1 to 0; erfc has exactly these limits and
// stays inside [0, 1] for any coefficients, so tails with F ~ 1e-4 and tiny errors cannot pull
// the model outside the physical range. A linear P is a Gaussian distribution of the stress
// ratio of the slip-regime states (a sum of many weakly correlated local stresses); the
// quadratic and cubic terms describe its skewness and tails. erfc is evaluated without
// cancellation in both tails (no 1 - erf), and P is linear in its coefficients, so starting
// values come from a linear least-squares fit of erfc^-1(2F). Monotonicity is checked on the
// fitted window instead of imposed by the parameterisation: monotone forms such as
// P' = a^2 + (b + c x)^2 have a singular Jacobian at the Gaussian point (b = c = 0), the very
// case of a well-behaved transition.
template <int kTerms>
class FractionAboveResidual {
 public:
  explicit FractionAboveResidual(const FitPoint* point) : point_(point) {}

  // Blocks: m [1], nu [1], shape c [kTerms], corrections (c_s, c_w) [2], omega [1].
  template <typename T>
  bool operator()(const T* m, const T* nu, const T* shape, const T* corrections, const T* omega,
                  T* residual) const {
    using std::erfc;
    using std::exp;
    using std::isfinite;
    const T x = (point_->u - m[0]) * exp(point_->log_l / nu[0]);
    const T lambda = exp(-omega[0] * point_->log_l_min);
    const T x_eff = x * (1.0 + corrections[1] * lambda) + corrections[0] * lambda;
    const T f = 0.5 * erfc(polynomial(shape, kTerms, x_eff));
    residual[0] = (f - point_->value) * point_->inv_se;
    return isfinite(residual[0]);
  }

 private:
  const FitPoint* point_;
};

// <gamma_slip> and <gamma_ms>, Eqs. (3)-(4), in the form
//   <gamma> = (L / L_ref)^(beta/nu) G(x_eff),   G(x) = exp(Q(x) + c_a lambda),
//   Q(x) = sum_{k<kTerms} q_k x^k,
// residual (<gamma>_model - <gamma>) / se.
//
// NOTE: why L^(beta/nu) G(x) and not |mu - mu_c|^(-beta) f_+-(L |mu - mu_c|^nu). The two are the
// same function (G(x) = |x|^(-beta) f_+-(|x|^nu) up to constants), but the two-branch form is a
// product of a factor that diverges or vanishes at mu = mu_c and a scaling function whose
// argument goes to zero there: every point near mu_c is a 0 * infinity cancellation, the
// derivative with respect to mu_c jumps when mu_c moves past a data point, and f_+ and f_- must
// be matched by hand. At finite L nothing is singular at mu_c: G is smooth through x = 0, so the
// G form has a residual that is analytic in every parameter, one branch, and no special points.
// G = exp(Q) keeps the model positive, and beta/nu enters linearly in log <gamma>, so starting
// values come from a linear fit of log <gamma>.
template <int kTerms>
class StrainResidual {
 public:
  explicit StrainResidual(const FitPoint* point) : point_(point) {}

  // Blocks: m [1], nu [1], beta/nu [1], shape q [kTerms], corrections (c_s, c_w, c_a) [3],
  // omega [1]. Fails (Ceres rejects the step) if the model would overflow.
  template <typename T>
  bool operator()(const T* m, const T* nu, const T* beta_over_nu, const T* shape,
                  const T* corrections, const T* omega, T* residual) const {
    using std::exp;
    using std::isfinite;
    const T x = (point_->u - m[0]) * exp(point_->log_l / nu[0]);
    const T lambda = exp(-omega[0] * point_->log_l_min);
    const T x_eff = x * (1.0 + corrections[1] * lambda) + corrections[0] * lambda;
    const T exponent = beta_over_nu[0] * point_->log_l + polynomial(shape, kTerms, x_eff) +
                       corrections[2] * lambda;
    if (!(exponent < 600.0)) return false;
    residual[0] = (exp(exponent) - point_->value) * point_->inv_se;
    return isfinite(residual[0]);
  }

 private:
  const FitPoint* point_;
};

// All points of one observable as one residual block: residual i is the point functor at
// points[i]. Same parameter blocks as the point functor. One block per observable instead of
// one per point saves Ceres's per-block bookkeeping, which costs as much as the model itself
// for these one-residual functors.
template <typename PointResidual>
class BatchResidual {
 public:
  BatchResidual(const FitPoint* points, int n) : points_(points), n_(n) {}

  template <typename... Args>
  bool operator()(Args... args) const {
    return evaluate(std::forward_as_tuple(args...),
                    std::make_index_sequence<sizeof...(Args) - 1>{});
  }

 private:
  template <typename Tuple, std::size_t... I>
  bool evaluate(Tuple blocks, std::index_sequence<I...>) const {
    auto* residuals = std::get<sizeof...(I)>(blocks);
    for (int i = 0; i < n_; ++i) {
      if (!PointResidual(points_ + i)(std::get<I>(blocks)..., residuals + i)) return false;
    }
    return true;
  }

  const FitPoint* points_;
  int n_;
};

// Autodiff cost functions for `terms` shape coefficients (1..kMaxShapeTerms) over `n` points
// (n = 1: one point). The caller owns the result (Ceres takes it in AddResidualBlock). The
// points must outlive it.
ceres::CostFunction* make_fraction_cost(int terms, const FitPoint* points, int n = 1);
ceres::CostFunction* make_strain_cost(int terms, const FitPoint* points, int n = 1);

// The models in doubles, for output and checks: x_eff and the model value at one point.
struct ModelCoefficients {
  double m = 0.0;
  double nu = 1.0;
  double beta_over_nu = 0.0;  // strains only
  std::array<double, kMaxShapeTerms> shape{};
  int terms = 1;
  std::array<double, kStrainCorrections> corrections{};  // (c_s, c_w[, c_a])
  double omega = 1.0;
};
double scaled_x(const ModelCoefficients& c, const FitPoint& p);
double fraction_model(const ModelCoefficients& c, const FitPoint& p);
double strain_model(const ModelCoefficients& c, const FitPoint& p);

}  // namespace fits
