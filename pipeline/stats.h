// Ensemble statistics with standard errors from run-to-run scatter.
//
// States within a run are correlated (consecutive states share most of their contacts), so the
// independent samples are runs. Two estimators:
//   - mean_over_runs: one value x_r per run; mean and standard error sd / sqrt(n);
//   - pooled_ratio: R = sum_r S_r / sum_r C_r (e.g. all gamma_slip strains over their number),
//     with the cluster-robust (delta-method) standard error
//       se^2 = n / (n - 1) * sum_r (S_r - R C_r)^2 / (sum_r C_r)^2,
//     which treats each run as one cluster of correlated measurements.
// With fewer than two runs the standard error is NaN (unknown), never zero.
#pragma once

#include <cstdint>
#include <limits>
#include <span>

namespace pipeline {

struct Estimate {
  double mean = std::numeric_limits<double>::quiet_NaN();
  double se = std::numeric_limits<double>::quiet_NaN();
  std::int64_t n = 0;  // runs that contributed
};

// Mean of the per-run values (all of them count).
Estimate mean_over_runs(std::span<const double> values);

// Pooled ratio over the runs with counts[r] > 0 (the others do not contribute).
Estimate pooled_ratio(std::span<const double> sums, std::span<const double> counts);

}  // namespace pipeline
