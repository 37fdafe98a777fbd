#include "pipeline/stats.h"

#include <cassert>
#include <cmath>

namespace pipeline {

Estimate mean_over_runs(std::span<const double> values) {
  Estimate e;
  e.n = static_cast<std::int64_t>(values.size());
  if (values.empty()) return e;
  double sum = 0.0;
  for (const double x : values) sum += x;
  const double n = static_cast<double>(values.size());
  e.mean = sum / n;
  if (values.size() >= 2) {
    double squares = 0.0;
    for (const double x : values) squares += (x - e.mean) * (x - e.mean);
    e.se = std::sqrt(squares / (n - 1.0) / n);
  }
  return e;
}

Estimate pooled_ratio(std::span<const double> sums, std::span<const double> counts) {
  assert(sums.size() == counts.size());
  Estimate e;
  double total_sum = 0.0;
  double total_count = 0.0;
  for (std::size_t r = 0; r < sums.size(); ++r) {
    if (!(counts[r] > 0.0)) continue;
    ++e.n;
    total_sum += sums[r];
    total_count += counts[r];
  }
  if (e.n == 0) return e;
  e.mean = total_sum / total_count;
  if (e.n >= 2) {
    double residual = 0.0;
    for (std::size_t r = 0; r < sums.size(); ++r) {
      if (!(counts[r] > 0.0)) continue;
      const double d = sums[r] - e.mean * counts[r];
      residual += d * d;
    }
    const double n = static_cast<double>(e.n);
    e.se = std::sqrt(n / (n - 1.0) * residual) / total_count;
  }
  return e;
}

}  // namespace pipeline
