// RunLayer: per-run counts and sums at each mu, the layer the tables are built from, and the
// aggregation that turns a choice of runs into table rows. The run bootstrap resamples runs
// within each ensemble and re-aggregates; the synthetic generator produces a RunLayer directly.
//
// Aggregation is the pipeline's, written out again here because fits/ must not include
// pipeline/ (DESIGN.md section 1); the per-run layer file is the contract between them:
//   F(mu_j)           mean over the runs with slip-regime states of n_at_or_above / n_states,
//                     se = sd / sqrt(n)
//   gamma_ms(mu_j)    mean over the runs that reached mu_j (value not NaN), same se; the others
//                     are counted as censored
//   gamma_slip(mu_j)  pooled ratio sum S_r / sum C_r over the runs with C_r > 0, with the
//                     cluster-robust se^2 = n/(n-1) sum (S_r - R C_r)^2 / (sum C_r)^2
// With fewer than two contributing runs the se is NaN. Sums run over the chosen runs in order,
// so choosing every run once reproduces the pipeline's tables bit for bit.
//
// File: per_run.h5 as written by `yieldscale analyze` (format "yieldscale per-run layer",
// format_version 1); only /mu, /ensembles/{dimension,N,p_tilde,first_run,n_runs},
// /F/{n_states,n_at_or_above}, /gamma_ms/value and /gamma_slip/{count,sum} are read, and
// /runs/seed where present (the runs' identities, which tell whether two layers' bootstraps pair).
//
// Not here: the random choice of runs (bootstrap.h), or anything about fitting.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "fits/table.h"

namespace fits {

// The runs of one ensemble (d, N, p~). Matrices are [run][grid point], row-major.
struct EnsembleRuns {
  int d = 0;
  std::int64_t N = 0;
  double L = 0.0;
  double p_tilde = 0.0;
  std::vector<double> mu;  // the grid, ascending [G]
  std::size_t n_runs = 0;
  std::vector<std::int64_t> f_states;       // [R] slip-regime states of each run
  std::vector<std::int64_t> f_at_or_above;  // [R][G]
  std::vector<std::int64_t> slip_count;     // [R][G]
  std::vector<double> slip_sum;             // [R][G]
  std::vector<double> ms_value;             // [R][G], NaN where the run never reached mu
  std::vector<std::int64_t> seeds;          // [R] from /runs/seed if the file has it, else empty

  std::size_t grid_size() const { return mu.size(); }
  // Checks the sizes of every array; throws std::invalid_argument naming the first wrong one.
  void validate() const;
};

struct RunLayer {
  std::vector<EnsembleRuns> ensembles;
};

// Table rows of one ensemble over a grid range, for one choice of runs.
struct EnsembleEstimates {
  std::vector<double> f, f_se, slip, slip_se, ms, ms_se;                      // [G]
  std::vector<std::int64_t> f_runs, f_states, slip_runs, slip_meas, ms_runs;  // [G]
  std::vector<std::int64_t> ms_censored;                                      // [G]
};

// Aggregates runs `picks` (indices into the ensemble, repetitions allowed) at grid points
// [j_begin, j_end); entries outside the range are left as they were. `out` is resized to G.
// F(mu_j) per run is precomputed by `fractions` (see run_fractions) to save a division per entry.
void aggregate_runs(const EnsembleRuns& runs, std::span<const double> fractions,
                    std::span<const std::uint32_t> picks, std::size_t j_begin, std::size_t j_end,
                    EnsembleEstimates& out);

// Per-run F values n_at_or_above / n_states ([R][G]; NaN for runs without slip-regime states).
std::vector<double> run_fractions(const EnsembleRuns& runs);

// The three tables from all runs once, in the pipeline's row order (d, N, p~, mu).
TableSet tables_from_layer(const RunLayer& layer);

// Reads per_run.h5; throws std::runtime_error naming the file and dataset on failure.
RunLayer read_run_layer(const std::filesystem::path& path);

// Writes the datasets read_run_layer reads, in the pipeline's layout (all ensembles must share
// one grid). For synthetic studies and tests.
void write_run_layer(const std::filesystem::path& path, const RunLayer& layer);

}  // namespace fits
