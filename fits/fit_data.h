// FitData: one (d, p~) group's table rows made ready for fitting: which rows are usable, the
// standard-error floor for rows whose error is zero, and where each row sits in the per-run
// layer (for the run bootstrap).
//
// A row is usable when
//   - its value and standard error are finite and it has at least `min_runs` contributing runs
//     (default 10: the standard error is itself estimated from the runs, with a relative
//     uncertainty of about 1/sqrt(2 (n - 1)), 24% at n = 10; used as a weight, an error from
//     two or three runs that agree by chance gives one edge row, e.g. gamma_slip where only a
//     few runs have an excursion, the weight of hundreds);
//   - F lies in [0, 1]; a strain is positive (the strain model is positive, and a mean strain of
//     exactly 0, e.g. gamma_ms where every prepared packing already has mu >= mu_j, is outside
//     the scaling regime);
//   - gamma_ms: at most `max_censored_fraction` of its runs are censored (never reached mu); the
//     mean over the runs that did is biased low, by more the more runs are censored.
//
// NOTE: standard-error floor. A usable row with se = 0 (F exactly 0 or exactly 1 in every run,
// or every run with the same strain) would get infinite weight. Its se is raised to the
// smallest positive se of the same observable and size: the resolution of that size's data
// (for F, the error of a row where a single run had a single short excursion across mu, which
// includes the run's correlation time). If no row of the size has a positive se: 1/n_states for
// F (one state in all the size's states), 1e-3 of the value for strains. Strains are floored in
// relative terms (se/value), F in absolute terms. The floor is applied again to every bootstrap
// replicate, whose resampled runs can be identical at a row.
//
// Not here: the |x| window and N_min (collapse_fit.h), which depend on the fit.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "fits/run_layer.h"
#include "fits/table.h"

namespace fits {

struct DataOptions {
  std::int64_t min_runs = 10;
  double max_censored_fraction = 0.05;
};

struct PreparedRow {
  std::int64_t N = 0;
  double L = 0.0;
  double mu = 0.0;
  double value = 0.0;
  double se = 0.0;        // after the floor
  double table_se = 0.0;  // as read
  std::int64_t n_meas = 0;
  std::int64_t n_runs = 0;
  bool usable = false;
  bool floored = false;
  int ensemble = -1;  // index into the group's EnsembleRuns, or -1
  int grid = -1;      // grid index in that ensemble, or -1
};

// Why rows were left out, per observable.
struct RowCounts {
  int total = 0;
  int usable = 0;
  int floored = 0;
  int no_error = 0;      // se NaN or fewer than min_runs runs
  int not_finite = 0;    // value NaN or infinite
  int out_of_range = 0;  // F outside [0, 1] or strain <= 0
  int censored = 0;      // gamma_ms with too many censored runs
};

struct PreparedGroup {
  GroupKey key;
  std::array<std::vector<PreparedRow>, kNumObservables> rows;
  std::array<bool, kNumObservables> present{};
  std::array<RowCounts, kNumObservables> counts;
  std::vector<std::int64_t> sizes;  // all sizes with a usable row, ascending

  // Sizes with at least one usable row of `observable`.
  std::vector<std::int64_t> usable_sizes(int observable) const;
};

PreparedGroup prepare_group(const Group& group, const DataOptions& options);

// Applies the floor rule to one observable's (value, se) arrays in place, for rows where
// `usable` is set; `n_meas` (F: states) supplies the 1/n_states fallback. Returns the number of
// rows floored. Rows must be sorted by N (as in PreparedGroup).
int floor_errors(int observable, std::span<const PreparedRow> rows, std::span<const double> values,
                 std::span<double> se);

}  // namespace fits
