// Synthetic studies with known scaling: a deterministic, seeded generator of per-run layers
// (and from them the tables) whose ensemble means follow Eqs. (2)-(4) exactly, with or without
// corrections to scaling, and whose noise has the structure of real runs.
//
// Truth (physical units, L = N^(1/d), lambda = L^(-omega)):
//   x      = (mu - mu_c) L^(1/nu),  x_eff = x (1 + c_w lambda) + c_s lambda,  z = x_eff / x_scale
//   F      = (1/2) erfc(P_F(z))
//   <gamma_slip> = L^(beta/nu)       exp(P_slip(z) + c_a lambda)
//   <gamma_ms>   = L^(beta_ms/nu_ms) exp(P_ms(z_ms) + c_a lambda)   (z_ms with nu_ms, its x_scale)
// with cubic polynomials P. These are members of the fitted model families (the fitter's x is a
// linear rescaling of z), so a correct fitter recovers the truth without model bias.
//
// Noise, per run (this is what makes run-to-run errors and the run bootstrap meaningful):
//   - F: a series of `states_per_run` slip-regime states with latent Gaussian
//     z_t = sqrt(1 - s) a_t + sqrt(s) zeta_r: a_t an AR(1) series with lag-one correlation
//     `state_correlation` (runs of correlated states), zeta_r a per-run offset with variance
//     share s = `run_offset_share`. A state is at or above mu_j when z_t >= sqrt(2) P_F(z_j), so
//     every state has exactly the probability F of being above, and the run's counts
//     n_at_or_above[j] are correlated across mu (one series for all of them).
//   - gamma_slip: the number of excursions below mu_j between states at or above it is counted
//     on the same series (the pipeline's definition, adjacent states excluded); their summed
//     length is drawn as a Gamma variable with mean count * <gamma_slip> * eta_r, eta_r a
//     lognormal per-run factor of mean 1 (spread `slip_run_spread`), shape `slip_length_shape`
//     per excursion. The lengths are drawn, not measured, so that the mean is known exactly.
//   - gamma_ms: <gamma_ms> exp(sigma W_j - sigma^2 / 2), W an AR(1) sequence over the grid
//     (correlation `ms_grid_correlation`), sigma = `ms_spread`; values above `gamma_max` are
//     censored (NaN) from there on up the grid.
// Generation is deterministic for a given seed (fits::Rng), on any platform.
//
// Not here: fitting. write_synthetic_study writes the files `yieldscale fit` reads.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <vector>

#include "fits/run_layer.h"
#include "fits/table.h"

namespace fits {

struct CorrectionTruth {
  double shift = 0.0;      // c_s
  double width = 0.0;      // c_w
  double amplitude = 0.0;  // c_a (strains)
};

struct ScalingTruth {
  double mu_c = 0.061;
  double nu = 1.09;
  double beta_over_nu = -1.05;
  double nu_ms = 1.8;
  double beta_ms_over_nu_ms = 0.25;
  double omega = 1.0;
  double f_x_scale = 0.12;
  std::array<double, 4> f_poly = {0.15, 0.70710678118654752, 0.04, 0.02};
  double slip_x_scale = 0.12;
  std::array<double, 4> slip_poly = {-1.7, 0.8, 0.08, 0.0};
  double ms_x_scale = 0.044;
  std::array<double, 4> ms_poly = {-3.0, 0.5, 0.05, 0.0};
  CorrectionTruth f_corrections;
  CorrectionTruth slip_corrections;
  CorrectionTruth ms_corrections;
};

double truth_F(const ScalingTruth& truth, double mu, double L);
double truth_gamma_slip(const ScalingTruth& truth, double mu, double L);
double truth_gamma_ms(const ScalingTruth& truth, double mu, double L);

struct SyntheticSpec {
  int d = 2;
  double p_tilde = 0.05;
  std::vector<std::int64_t> sizes = {32, 64, 128, 256, 512, 1024};
  // The common mu grid; per-size grids (same order as sizes) replace it where given.
  double mu_min = 0.0;
  double mu_max = 0.14;
  double mu_step = 0.002;
  std::vector<std::vector<double>> grids;
  int runs_per_size = 100;
  int states_per_run = 1000;
  double state_correlation = 0.9;
  double run_offset_share = 0.2;
  double slip_run_spread = 0.2;
  double slip_length_shape = 1.0;
  double ms_spread = 0.3;
  double ms_grid_correlation = 0.9;
  double gamma_max = std::numeric_limits<double>::infinity();
  ScalingTruth truth;
};

// The grid of size index i.
std::vector<double> synthetic_grid(const SyntheticSpec& spec, std::size_t i);

// Throws std::invalid_argument for a spec that cannot be generated (e.g. a non-monotone F).
RunLayer generate_run_layer(const SyntheticSpec& spec, std::uint64_t seed);

// Tables with independent Gaussian noise per row and exactly known standard errors: F with
// se = sqrt(F (1 - F) / n_eff) + 1e-4, strains with se = relative_se * value. For checks of the
// parametric bootstrap (CSV-only input); n_runs is set to runs_per_size.
TableSet generate_independent_tables(const SyntheticSpec& spec, std::uint64_t seed, double n_eff,
                                     double relative_se);

// Writes F.csv, gamma_slip.csv, gamma_ms.csv and (if every size shares one grid) per_run.h5
// into `dir` (created if needed).
void write_synthetic_study(const std::filesystem::path& dir, const RunLayer& layer);

}  // namespace fits
