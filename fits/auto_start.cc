#include "fits/auto_start.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/percentile.h"
#include "fits/fit_points.h"

namespace fits {
namespace {

constexpr double kUpper = common::kOneSigmaUpper;
constexpr double kLower = common::kOneSigmaLower;
constexpr int kScanMuPoints = 41;
constexpr int kScanNuPoints = 17;
constexpr int kScanNuMsPoints = 25;
constexpr double kScanNuMin = 0.3;
constexpr double kScanNuMax = 6.0;
constexpr double kDefaultWidthFraction = 1.0 / 12.0;

// Weighted pool-adjacent-violators fit of a non-increasing sequence.
std::vector<double> decreasing_fit(const std::vector<double>& y, const std::vector<double>& w) {
  struct Block {
    double value;
    double weight;
    std::size_t count;
  };
  std::vector<Block> blocks;
  for (std::size_t i = 0; i < y.size(); ++i) {
    blocks.push_back({y[i], w[i], 1});
    while (blocks.size() > 1 && blocks[blocks.size() - 2].value < blocks.back().value) {
      Block b = blocks.back();
      blocks.pop_back();
      Block& a = blocks.back();
      const double weight = a.weight + b.weight;
      a.value = (a.value * a.weight + b.value * b.weight) / weight;
      a.weight = weight;
      a.count += b.count;
    }
  }
  std::vector<double> out;
  for (const Block& b : blocks) out.insert(out.end(), b.count, b.value);
  return out;
}

// Where the non-increasing sequence `f` over `mu` first falls to `level` or below.
double crossing(const std::vector<double>& mu, const std::vector<double>& f, double level) {
  for (std::size_t k = 1; k < f.size(); ++k) {
    if (f[k - 1] > level && f[k] <= level) {
      const double t = (f[k - 1] - level) / (f[k - 1] - f[k]);
      return mu[k - 1] + t * (mu[k] - mu[k - 1]);
    }
  }
  return NAN;
}

// Least-squares line y = a + b x; returns {a, b}, NaN if degenerate.
std::pair<double, double> line_fit(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  if (x.size() < 2) return {NAN, NAN};
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sx += x[i];
    sy += y[i];
    sxx += x[i] * x[i];
    sxy += x[i] * y[i];
  }
  const double det = n * sxx - sx * sx;
  if (!(std::fabs(det) > 1e-300)) return {NAN, NAN};
  const double b = (n * sxy - sx * sy) / det;
  return {(sy - b * sx) / n, b};
}

std::string format(double x) {
  std::ostringstream s;
  s.precision(4);
  s << x;
  return s.str();
}

double nu_grid(int k, int n) {
  return kScanNuMin * std::pow(kScanNuMax / kScanNuMin, static_cast<double>(k) / (n - 1));
}

WindowSpec window_of(int observable, double x_window) {
  WindowSpec w;
  w.observables[static_cast<std::size_t>(observable)] = true;
  w.n_min = 0;
  w.x_window = x_window;
  return w;
}

}  // namespace

SizeCrossing f_crossings(std::span<const PreparedRow> rows) {
  SizeCrossing c;
  std::vector<double> mu, f, w;
  for (const PreparedRow& row : rows) {
    if (!row.usable) continue;
    c.N = row.N;
    c.L = row.L;
    mu.push_back(row.mu);
    f.push_back(row.value);
    w.push_back(1.0 / (row.se * row.se));
  }
  if (mu.size() < 2) return c;
  const std::vector<double> monotone = decreasing_fit(f, w);
  c.mu_84 = crossing(mu, monotone, kUpper);
  c.mu_50 = crossing(mu, monotone, 0.5);
  c.mu_16 = crossing(mu, monotone, kLower);
  if (std::isfinite(c.mu_84) && std::isfinite(c.mu_16)) {
    c.width = 0.5 * (c.mu_16 - c.mu_84);
  } else if (std::isfinite(c.mu_84) && std::isfinite(c.mu_50)) {
    c.width = c.mu_50 - c.mu_84;
  } else if (std::isfinite(c.mu_50) && std::isfinite(c.mu_16)) {
    c.width = c.mu_16 - c.mu_50;
  }
  if (!(c.width > 0.0)) c.width = NAN;
  c.mu_half = c.mu_50;
  if (!std::isfinite(c.mu_half) && std::isfinite(c.width)) {
    c.mu_half = std::isfinite(c.mu_84) ? c.mu_84 + c.width : c.mu_16 - c.width;
  }
  return c;
}

GroupStart find_start(const PreparedGroup& group, const StartOptions& options) {
  GroupStart start;
  const int f = index_of(Observable::kF);
  const int slip = index_of(Observable::kGammaSlip);
  const int ms = index_of(Observable::kGammaMs);
  const auto usable = [&](int o) {
    return group.present[static_cast<std::size_t>(o)] && group.usable_sizes(o).size() >= 2;
  };
  if (group.sizes.size() < 2) {
    start.method = "none";
    start.notes.push_back("fewer than two system sizes with usable rows");
    return start;
  }
  double log_sum = 0.0;
  for (const std::int64_t n : group.sizes)
    log_sum += std::log(std::pow(static_cast<double>(n), 1.0 / group.key.d));
  start.axes.L_ref = std::exp(log_sum / static_cast<double>(group.sizes.size()));

  double mu_lo = INFINITY;
  double mu_hi = -INFINITY;
  for (const auto& rows : group.rows) {
    for (const PreparedRow& row : rows) {
      if (!row.usable) continue;
      mu_lo = std::min(mu_lo, row.mu);
      mu_hi = std::max(mu_hi, row.mu);
    }
  }
  ParameterState& state = start.state;
  state.omega[0] = 1.0;
  const Bounds& bounds = options.bounds;
  bool have_mu_c = false;

  // 1-4: F crossings.
  if (usable(f)) {
    const auto& rows = group.rows[static_cast<std::size_t>(f)];
    std::size_t begin = 0;
    while (begin < rows.size()) {
      std::size_t end = begin;
      while (end < rows.size() && rows[end].N == rows[begin].N) ++end;
      SizeCrossing c = f_crossings(std::span<const PreparedRow>(rows).subspan(begin, end - begin));
      if (c.N > 0) start.crossings.push_back(c);
      begin = end;
    }
    std::vector<double> log_l, log_width;
    for (const SizeCrossing& c : start.crossings) {
      if (!std::isfinite(c.width)) continue;
      log_l.push_back(std::log(c.L));
      log_width.push_back(std::log(c.width));
    }
    if (log_l.size() >= 2) {
      const auto [a, b] = line_fit(log_l, log_width);
      double nu = 1.0;
      if (std::isfinite(b) && b < -0.05) {
        nu = std::clamp(-1.0 / b, std::max(bounds.nu_min, kScanNuMin),
                        std::min(bounds.nu_max, kScanNuMax));
      } else {
        start.notes.push_back("the F width does not shrink with L (slope " + format(b) +
                              "); nu starts at 1");
      }
      const double width = std::exp(a + (std::isfinite(b) ? b : 0.0) * std::log(start.axes.L_ref));
      std::vector<double> z, half;
      for (const SizeCrossing& c : start.crossings) {
        if (!std::isfinite(c.mu_half)) continue;
        z.push_back(std::pow(c.L, -1.0 / nu));
        half.push_back(c.mu_half);
      }
      double mu_c = NAN;
      if (z.size() >= 3) {
        mu_c = line_fit(z, half).first;
      } else if (!half.empty()) {
        mu_c = half.back();  // the largest size's crossing
      }
      if (std::isfinite(mu_c) && std::isfinite(width) && width > 0.0) {
        if (mu_c < mu_lo || mu_c > mu_hi) {
          start.notes.push_back("the extrapolated F crossing " + format(mu_c) +
                                " lies outside the data; clamped");
          mu_c = std::clamp(mu_c, mu_lo, mu_hi);
        }
        start.axes.mu_c0 = mu_c;
        start.axes.mu_width = width;
        state.nu[0] = nu;
        have_mu_c = true;
        start.method = "F crossings: mu_c " + format(mu_c) + " from mu_1/2(L) over " +
                       std::to_string(half.size()) + " sizes, nu " + format(nu) +
                       " from the width slope over " + std::to_string(log_l.size()) + " sizes";
      }
    }
    if (!have_mu_c) start.notes.push_back("F does not cross the transition at two sizes");
  }

  // Scan when F gave nothing: the first usable observable decides mu_c and its nu.
  if (!have_mu_c) {
    int primary = -1;
    for (const int o : {f, slip, ms}) {
      if (usable(o)) {
        primary = o;
        break;
      }
    }
    if (primary < 0 || !(mu_hi > mu_lo)) {
      start.method = "none";
      start.notes.push_back("no observable has usable rows at two sizes");
      return start;
    }
    start.axes.mu_width = (mu_hi - mu_lo) * kDefaultWidthFraction;
    start.axes.mu_c0 = 0.5 * (mu_lo + mu_hi);
    const int terms = primary == f ? options.f_terms : options.strain_terms;
    // Every usable row of the observable, whatever the candidate: a window that moves with the
    // candidate would favour candidates that leave few points to fit.
    const WindowSpec window = window_of(primary, INFINITY);
    double best = INFINITY;
    double best_m = 0.0;
    double best_nu = 1.0;
    for (int i = 0; i < kScanMuPoints; ++i) {
      const double mu = mu_lo + (mu_hi - mu_lo) * (i + 0.5) / kScanMuPoints;
      for (int k = 0; k < kScanNuPoints; ++k) {
        ParameterState trial = state;
        trial.m[0] = start.axes.scaled_mu(mu);
        trial.nu[0] = trial.nu_ms[0] = nu_grid(k, kScanNuPoints);
        const std::vector<FitPoint> points = select_points(group, start.axes, window, trial);
        if (count_sizes(points, primary) < 2) continue;
        const LinearFit fit = linear_shape_fit(points, primary, terms, primary != f, bounds, trial);
        if (!fit.ok || fit.n_sizes < 2) continue;
        const double score = fit.chi2_per_dof();
        if (score < best) {
          best = score;
          best_m = trial.m[0];
          best_nu = trial.nu[0];
        }
      }
    }
    if (!std::isfinite(best)) {
      start.method = "none";
      start.notes.push_back("the (mu_c, nu) scan found no window with two sizes");
      return start;
    }
    start.axes.mu_c0 = start.axes.mu_c_of(best_m);
    state.nu[0] = best_nu;
    state.nu_ms[0] = best_nu;
    start.method =
        std::string("scan of the linear ") + observable_name(static_cast<Observable>(primary)) +
        " collapse over (mu_c, nu): mu_c " + format(start.axes.mu_c0) + ", nu " + format(best_nu);
  }
  state.m[0] = 0.0;

  // nu_ms: scan at the mu_c found (unless gamma_ms alone set it above).
  if (usable(ms) && (usable(f) || usable(slip))) {
    const WindowSpec window = window_of(ms, options.x_window);
    double best = INFINITY;
    double best_nu = state.nu[0];
    for (int k = 0; k < kScanNuMsPoints; ++k) {
      ParameterState trial = state;
      trial.nu_ms[0] = nu_grid(k, kScanNuMsPoints);
      const std::vector<FitPoint> points = select_points(group, start.axes, window, trial);
      const LinearFit fit = linear_shape_fit(points, ms, options.strain_terms, true, bounds, trial);
      if (!fit.ok || fit.n_sizes < 2) continue;
      if (fit.chi2_per_dof() < best) {
        best = fit.chi2_per_dof();
        best_nu = trial.nu_ms[0];
      }
    }
    state.nu_ms[0] = best_nu;
    start.method += "; nu_ms " + format(best_nu) + " from a scan of the linear gamma_ms collapse";
  }
  state.nu[0] = std::clamp(state.nu[0], bounds.nu_min, bounds.nu_max);
  state.nu_ms[0] = std::clamp(state.nu_ms[0], bounds.nu_min, bounds.nu_max);

  // Shapes and beta/nu.
  for (const int o : {f, slip, ms}) {
    if (!group.present[static_cast<std::size_t>(o)]) continue;
    const std::vector<FitPoint> points =
        select_points(group, start.axes, window_of(o, options.x_window), state);
    linear_shape_fit(points, o, o == f ? options.f_terms : options.strain_terms, o != f, bounds,
                     state);
  }
  start.ok = true;
  return start;
}

}  // namespace fits
