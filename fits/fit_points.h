// FitPoints: the data points of one fit (observables, N_min, |x| window) and the linear
// least-squares fits that give the shape coefficients for a trial (mu_c, nu).
//
// Window: a usable row of a fitted observable enters if N >= N_min and |x| <= x_window, with x
// the scaled variable of scaling_model.h at the given state (without corrections; nu_ms for
// gamma_ms). The window is in units of the F transition width at L_ref: |x| <= 3 keeps, at every
// size, the mu within about three transition widths of mu_c.
//
// Linear starts (corrections zero):
//   F:      erfc^-1(2F) = P(x), from the rows with 0.02 <= F <= 0.98, weights 1/se of the
//           transformed value (delta method: se_P = se_F sqrt(pi) exp(P^2));
//   strain: log <gamma> = (beta/nu) log(L/L_ref) + Q(x), weights <gamma>/se.
// Both are exact for data on the model, so the nonlinear fit starts at the answer up to noise.
//
// Not here: the nonlinear fit (collapse_fit.h).
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "fits/fit_data.h"
#include "fits/parameters.h"

namespace fits {

struct WindowSpec {
  std::array<bool, kNumObservables> observables{};
  std::int64_t n_min = 0;
  double x_window = 3.0;
};

// The smallest L with N >= n_min among the usable rows of the fitted observables (the L_min of
// the corrections), or 0 if there is none.
double smallest_size(const PreparedGroup& group, const WindowSpec& window);

std::vector<FitPoint> select_points(const PreparedGroup& group, const ScaledAxes& axes,
                                    const WindowSpec& window, const ParameterState& state);

// Result of a linear shape fit.
struct LinearFit {
  bool ok = false;
  double chi2 = 0.0;
  int n_points = 0;
  int n_parameters = 0;
  int n_sizes = 0;
  double chi2_per_dof() const;  // infinity without degrees of freedom
};

// Fits the shape of `observable` (and its beta/nu, if `with_beta`) at state's (m, nu) by
// linear least squares over `points`, writing the coefficients into `state` (terms beyond
// `terms` are zeroed; fewer are fitted when there are too few points). beta/nu is clamped to
// `bounds`.
LinearFit linear_shape_fit(std::span<const FitPoint> points, int observable, int terms,
                           bool with_beta, const Bounds& bounds, ParameterState& state);

// Number of distinct sizes (by log_l) among the points of `observable` (all if -1).
int count_sizes(std::span<const FitPoint> points, int observable);

}  // namespace fits
