#include "fits/synthetic.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "fits/random.h"

namespace fits {
namespace {

double cubic(const std::array<double, 4>& c, double z) {
  return ((c[3] * z + c[2]) * z + c[1]) * z + c[0];
}

double lambda_of(const ScalingTruth& t, double L) { return std::pow(L, -t.omega); }

double z_of(double mu, double L, double mu_c, double nu, double x_scale, const CorrectionTruth& c,
            double lambda) {
  const double x = (mu - mu_c) * std::pow(L, 1.0 / nu);
  return (x * (1.0 + c.width * lambda) + c.shift * lambda) / x_scale;
}

}  // namespace

double truth_F(const ScalingTruth& t, double mu, double L) {
  const double lambda = lambda_of(t, L);
  return 0.5 * std::erfc(cubic(t.f_poly,
                               z_of(mu, L, t.mu_c, t.nu, t.f_x_scale, t.f_corrections, lambda)));
}

double truth_gamma_slip(const ScalingTruth& t, double mu, double L) {
  const double lambda = lambda_of(t, L);
  const double z = z_of(mu, L, t.mu_c, t.nu, t.slip_x_scale, t.slip_corrections, lambda);
  return std::pow(L, t.beta_over_nu) *
         std::exp(cubic(t.slip_poly, z) + t.slip_corrections.amplitude * lambda);
}

double truth_gamma_ms(const ScalingTruth& t, double mu, double L) {
  const double lambda = lambda_of(t, L);
  const double z = z_of(mu, L, t.mu_c, t.nu_ms, t.ms_x_scale, t.ms_corrections, lambda);
  return std::pow(L, t.beta_ms_over_nu_ms) *
         std::exp(cubic(t.ms_poly, z) + t.ms_corrections.amplitude * lambda);
}

std::vector<double> synthetic_grid(const SyntheticSpec& spec, std::size_t i) {
  if (i < spec.grids.size() && !spec.grids[i].empty()) return spec.grids[i];
  std::vector<double> grid;
  const int n = static_cast<int>(std::floor((spec.mu_max - spec.mu_min) / spec.mu_step + 1e-9)) + 1;
  for (int j = 0; j < n; ++j) {
    // Rounded to 12 significant digits, as the pipeline's grids are.
    const double mu = spec.mu_min + j * spec.mu_step;
    grid.push_back(std::round(mu * 1e12) / 1e12);
  }
  return grid;
}

RunLayer generate_run_layer(const SyntheticSpec& spec, std::uint64_t seed) {
  if (spec.runs_per_size < 1 || spec.states_per_run < 2) {
    throw std::invalid_argument("synthetic spec: need at least one run and two states per run");
  }
  if (!(spec.state_correlation >= 0.0 && spec.state_correlation < 1.0) ||
      !(spec.run_offset_share >= 0.0 && spec.run_offset_share < 1.0)) {
    throw std::invalid_argument("synthetic spec: correlations must lie in [0, 1)");
  }
  const ScalingTruth& t = spec.truth;
  RunLayer layer;
  for (std::size_t i = 0; i < spec.sizes.size(); ++i) {
    EnsembleRuns e;
    e.d = spec.d;
    e.N = spec.sizes[i];
    e.L = std::pow(static_cast<double>(e.N), 1.0 / e.d);
    e.p_tilde = spec.p_tilde;
    e.mu = synthetic_grid(spec, i);
    e.n_runs = static_cast<std::size_t>(spec.runs_per_size);
    const std::size_t g = e.mu.size();
    const double lambda = lambda_of(t, e.L);

    // Thresholds on the latent Gaussian: above mu_j iff z >= theta_j.
    std::vector<double> theta(g);
    std::vector<double> slip_mean(g);
    std::vector<double> ms_mean(g);
    for (std::size_t j = 0; j < g; ++j) {
      theta[j] = std::sqrt(2.0) * cubic(t.f_poly, z_of(e.mu[j], e.L, t.mu_c, t.nu, t.f_x_scale,
                                                       t.f_corrections, lambda));
      if (j > 0 && theta[j] < theta[j - 1]) {
        throw std::invalid_argument("synthetic spec: P_F is not increasing over the grid");
      }
      slip_mean[j] = truth_gamma_slip(t, e.mu[j], e.L);
      ms_mean[j] = truth_gamma_ms(t, e.mu[j], e.L);
    }

    e.f_states.assign(e.n_runs, spec.states_per_run);
    e.f_at_or_above.assign(e.n_runs * g, 0);
    e.slip_count.assign(e.n_runs * g, 0);
    e.slip_sum.assign(e.n_runs * g, 0.0);
    e.ms_value.assign(e.n_runs * g, 0.0);
    Rng rng(seed, static_cast<std::uint64_t>(e.N));
    const double rho = spec.state_correlation;
    const double innovation = std::sqrt(1.0 - rho * rho);
    const double keep = std::sqrt(1.0 - spec.run_offset_share);
    const double offset_scale = std::sqrt(spec.run_offset_share);
    std::vector<std::int64_t> level_count(g + 1);
    std::vector<std::int64_t> transitions(g + 1);
    for (std::size_t r = 0; r < e.n_runs; ++r) {
      const std::size_t row = r * g;
      // F and the excursion counts from one correlated series.
      std::fill(level_count.begin(), level_count.end(), 0);
      std::fill(transitions.begin(), transitions.end(), 0);
      const double offset = offset_scale * rng.normal();
      double a = rng.normal();
      std::size_t previous = 0;
      for (int s = 0; s < spec.states_per_run; ++s) {
        if (s > 0) a = rho * a + innovation * rng.normal();
        const double z = keep * a + offset;
        const std::size_t level = static_cast<std::size_t>(
            std::upper_bound(theta.begin(), theta.end(), z) - theta.begin());
        ++level_count[level];
        if (s > 0 && level < previous) {
          // Above at s - 1 and below at s for grid points level <= j < previous.
          ++transitions[level];
          --transitions[previous];
        }
        previous = level;
      }
      const std::size_t last_level = previous;
      std::int64_t above = 0;
      std::int64_t open = 0;
      for (std::size_t j = g; j-- > 0;) {
        above += level_count[j + 1];
        e.f_at_or_above[row + j] = above;
      }
      for (std::size_t j = 0; j < g; ++j) {
        open += transitions[j];
        // The last excursion is still open if the run ends below mu_j.
        e.slip_count[row + j] = open - (j >= last_level && open > 0 ? 1 : 0);
      }
      // gamma_slip lengths.
      const double eta = std::exp(spec.slip_run_spread * rng.normal() -
                                  0.5 * spec.slip_run_spread * spec.slip_run_spread);
      for (std::size_t j = 0; j < g; ++j) {
        const std::int64_t c = e.slip_count[row + j];
        if (c <= 0) continue;
        const double k = spec.slip_length_shape;
        e.slip_sum[row + j] = rng.gamma(k * static_cast<double>(c)) * slip_mean[j] * eta / k;
      }
      // gamma_ms.
      const double sigma = spec.ms_spread;
      const double rho_ms = spec.ms_grid_correlation;
      double w = rng.normal();
      bool censored = false;
      for (std::size_t j = 0; j < g; ++j) {
        if (j > 0) w = rho_ms * w + std::sqrt(1.0 - rho_ms * rho_ms) * rng.normal();
        const double value = ms_mean[j] * std::exp(sigma * w - 0.5 * sigma * sigma);
        censored = censored || value > spec.gamma_max;
        e.ms_value[row + j] = censored ? std::numeric_limits<double>::quiet_NaN() : value;
      }
    }
    e.validate();
    layer.ensembles.push_back(std::move(e));
  }
  return layer;
}

TableSet generate_independent_tables(const SyntheticSpec& spec, std::uint64_t seed, double n_eff,
                                     double relative_se) {
  TableSet set;
  std::array<Table, kNumObservables> tables;
  for (const Observable o : kAllObservables)
    tables[static_cast<std::size_t>(index_of(o))].observable = o;
  Rng rng(seed, 0xF17);
  for (std::size_t i = 0; i < spec.sizes.size(); ++i) {
    TableRow base;
    base.d = spec.d;
    base.N = spec.sizes[i];
    base.L = std::pow(static_cast<double>(base.N), 1.0 / base.d);
    base.p_tilde = spec.p_tilde;
    base.n_runs = spec.runs_per_size;
    for (const double mu : synthetic_grid(spec, i)) {
      base.mu = mu;
      TableRow f = base;
      const double f_true = truth_F(spec.truth, mu, base.L);
      f.se = std::sqrt(f_true * (1.0 - f_true) / n_eff) + 1e-4;
      f.value = f_true + f.se * rng.normal();
      f.n_meas = static_cast<std::int64_t>(n_eff);
      tables[0].rows.push_back(f);
      TableRow slip = base;
      const double slip_true = truth_gamma_slip(spec.truth, mu, base.L);
      slip.se = relative_se * slip_true;
      slip.value = slip_true + slip.se * rng.normal();
      slip.n_meas = spec.runs_per_size;
      tables[1].rows.push_back(slip);
      TableRow ms = base;
      const double ms_true = truth_gamma_ms(spec.truth, mu, base.L);
      ms.se = relative_se * ms_true;
      ms.value = ms_true + ms.se * rng.normal();
      ms.n_meas = spec.runs_per_size;
      tables[2].rows.push_back(ms);
    }
  }
  for (std::size_t i = 0; i < tables.size(); ++i) set.tables[i] = std::move(tables[i]);
  return set;
}

void write_synthetic_study(const std::filesystem::path& dir, const RunLayer& layer) {
  std::filesystem::create_directories(dir);
  const TableSet tables = tables_from_layer(layer);
  for (const Observable o : kAllObservables) {
    const auto& table = tables.tables[static_cast<std::size_t>(index_of(o))];
    write_table_csv(dir / (std::string(observable_name(o)) + ".csv"), *table);
  }
  bool one_grid = true;
  for (const EnsembleRuns& e : layer.ensembles)
    one_grid = one_grid && e.mu == layer.ensembles.front().mu;
  if (one_grid) write_run_layer(dir / "per_run.h5", layer);
}

}  // namespace fits
