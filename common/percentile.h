// Percentiles of sorted samples, and the one-sigma error taken from them: half the central 68%
// range (Phi(-1) to Phi(1)), which one failed or wild sample cannot inflate as it can a standard
// deviation. The bootstrap errors of fits/ and the paired shifts of reports/ use it.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace common {

inline constexpr double kOneSigmaLower = 0.158655253931457;  // Phi(-1)
inline constexpr double kOneSigmaUpper = 0.841344746068543;  // Phi(1)

// The q-quantile of ascending `sorted`, interpolated linearly between order statistics; NaN if
// empty.
inline double quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return std::numeric_limits<double>::quiet_NaN();
  const double position = q * static_cast<double>(sorted.size() - 1);
  const std::size_t i = static_cast<std::size_t>(std::floor(position));
  const std::size_t j = std::min(i + 1, sorted.size() - 1);
  const double t = position - static_cast<double>(i);
  return sorted[i] + t * (sorted[j] - sorted[i]);
}

// Half the range from the kOneSigmaLower to the kOneSigmaUpper quantile of ascending `sorted`.
inline double one_sigma_half_range(const std::vector<double>& sorted) {
  return 0.5 * (quantile(sorted, kOneSigmaUpper) - quantile(sorted, kOneSigmaLower));
}

}  // namespace common
