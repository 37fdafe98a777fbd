// MuGrid: the sorted values of the stress ratio mu at which F, gamma_ms and gamma_slip are
// evaluated, and the one comparison every accumulator shares.
//
// A state with stress ratio x is "at or above" grid point mu_j exactly when x >= mu_j. Since the
// grid is sorted, that holds for a prefix j < level(x) of the grid, where level(x) is the number
// of grid points <= x. Accumulators work on levels only, so a tie (x == mu_j) is decided once,
// here, with the same >= everywhere.
//
// level() costs O(1) on a uniform grid (a range, or a list that is uniform to rounding) and
// O(log G) otherwise; either way the result is exactly the count of values <= x.
//
// Not here: where the grid comes from (AnalysisSettings) or what is evaluated on it.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace pipeline {

class MuGrid {
 public:
  // The default grid: 0 to 0.2 in steps of 0.001 (201 points).
  MuGrid();

  // Points min, min + step, ... up to max (inclusive within a relative 1e-9 of a step), each
  // rounded to 12 significant digits so that 0.071 is the double nearest 0.071. Throws
  // std::invalid_argument unless min, max and step are finite, step > 0, max >= min and the
  // grid has at most kMaxPoints points.
  static MuGrid range(double min, double max, double step);
  // An explicit list; throws std::invalid_argument unless it is non-empty, finite, strictly
  // increasing and at most kMaxPoints long.
  static MuGrid list(std::vector<double> values);

  static constexpr std::size_t kMaxPoints = 1'000'000;

  std::span<const double> values() const { return values_; }
  std::size_t size() const { return values_.size(); }
  double operator[](std::size_t j) const { return values_[j]; }
  // Whether level() takes the O(1) path.
  bool uniform() const { return uniform_; }

  // Number of grid points <= x, in [0, size()]. x must not be NaN.
  std::int32_t level(double x) const {
    if (!uniform_) return level_by_search(x);
    const double t = (x - origin_) * inverse_step_;
    std::int32_t k;
    if (!(t >= 0.0)) {
      k = 0;
    } else if (t >= size_as_double_) {
      k = static_cast<std::int32_t>(values_.size());
    } else {
      k = static_cast<std::int32_t>(t) + 1;
    }
    // The guess is off by at most one where rounding of the stored values matters.
    while (k > 0 && x < values_[static_cast<std::size_t>(k - 1)]) --k;
    while (static_cast<std::size_t>(k) < values_.size() &&
           x >= values_[static_cast<std::size_t>(k)])
      ++k;
    return k;
  }

  // out[i] = level(x[i]); out.size() must equal x.size().
  void levels(std::span<const double> x, std::span<std::int32_t> out) const;

  bool operator==(const MuGrid& other) const { return values_ == other.values_; }

 private:
  explicit MuGrid(std::vector<double> values);
  std::int32_t level_by_search(double x) const;

  std::vector<double> values_;
  bool uniform_ = false;
  double origin_ = 0.0;
  double inverse_step_ = 0.0;
  double size_as_double_ = 0.0;
};

}  // namespace pipeline
