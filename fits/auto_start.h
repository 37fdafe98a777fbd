// AutoStart: the starting point of a group's fits, found from the data alone (no hand-tuned
// values), and the scaled axes of the group (scaling_model.h).
//
// With F (at least two sizes whose F crosses the transition):
//   1. per size, F made monotone (weighted pool-adjacent-violators, which removes noise
//      crossings), then the mu where it crosses 0.8413, 0.5 and 0.1587 (a Gaussian's +-1 sigma
//      and centre), by linear interpolation; the width s(L) is half the 84-16 distance (or the
//      50-84 or 16-50 distance when the grid does not reach both);
//   2. nu from the slope of log s(L) against log L: s ~ L^(-1/nu);
//   3. mu_c from the crossings mu_1/2(L) = mu_c + a L^(-1/nu) (linear in mu_c and a);
//   4. the axes: L_ref = geometric mean of the sizes, w = s(L_ref) from the fitted line,
//      mu_c0 = mu_c.
// Without F, or if F gives fewer than two widths: a grid scan over (mu_c, nu) of the linear
// shape fit (fit_points.h) of the first present strain, minimising chi2/dof (w = the mu range
// / 12, L_ref as above).
// nu_ms: a scan over nu_ms of the linear gamma_ms fit at the mu_c found. Shapes and beta/nu of
// every observable: linear fits at the start. Corrections start at zero, omega at 1.
//
// Not here: the multistart around this point and the nonlinear fit (collapse_fit.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "fits/fit_data.h"
#include "fits/parameters.h"

namespace fits {

struct StartOptions {
  double x_window = 3.0;
  int f_terms = 4;
  int strain_terms = 4;
  Bounds bounds;
};

struct SizeCrossing {
  std::int64_t N = 0;
  double L = 0.0;
  double mu_84 = NAN;  // F crosses 0.8413
  double mu_50 = NAN;
  double mu_16 = NAN;
  double mu_half = NAN;  // mu_50, or extrapolated from the other two levels
  double width = NAN;
};

struct GroupStart {
  bool ok = false;
  std::string method;  // how mu_c and nu were found
  std::vector<std::string> notes;
  ScaledAxes axes;
  ParameterState state;  // m = 0 (mu_c = mu_c0)
  std::vector<SizeCrossing> crossings;
};

GroupStart find_start(const PreparedGroup& group, const StartOptions& options);

// Crossings of one size's F rows (sorted by mu, usable only), for diagnostics and tests.
SizeCrossing f_crossings(std::span<const PreparedRow> rows);

}  // namespace fits
