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
    if (!(t >= 0.0)) return corrected(x, 0);
    if (t >= size_as_double_) return corrected(x, size_);
    const auto whole = static_cast<std::int32_t>(t);
    const double fraction = t - static_cast<double>(whole);
    // On a lattice grid, x more than kLatticeSlack steps from every lattice point is exactly
    // past `whole + 1` grid values: no table lookup. Near a grid value (ties) the lookups decide.
    if (lattice_ && fraction > kLatticeSlack && fraction < 1.0 - kLatticeSlack) return whole + 1;
    return corrected(x, whole + 1);
  }

  // out[i] = level(x[i]); out.size() must equal x.size().
  void levels(std::span<const double> x, std::span<std::int32_t> out) const;

  bool operator==(const MuGrid& other) const { return values_ == other.values_; }

 private:
  // How far from a lattice point (in steps) the arithmetic guess alone is trusted: far above
  // the rounding of the guess and of the stored values (1e-9 steps), far below a step.
  static constexpr double kLatticeSlack = 1e-6;

  explicit MuGrid(std::vector<double> values);
  std::int32_t level_by_search(double x) const;
  // The exact level from a guess k that is off by at most one (every value lies within a
  // quarter step of its lattice point): one branchless correction each way. padded_[k] is
  // value k - 1, padded_[0] = -inf.
  std::int32_t corrected(double x, std::int32_t k) const {
    k -= static_cast<std::int32_t>(x < padded_[static_cast<std::size_t>(k)]);
    k += static_cast<std::int32_t>(k < size_) &
         static_cast<std::int32_t>(x >= padded_[static_cast<std::size_t>(k) + 1]);
    return k;
  }

  std::vector<double> values_;
  std::vector<double> padded_;  // -inf, values..., +inf
  std::int32_t size_ = 0;
  bool uniform_ = false;
  bool lattice_ = false;  // uniform, every value within 1e-9 steps of its lattice point
  double origin_ = 0.0;
  double inverse_step_ = 0.0;
  double size_as_double_ = 0.0;
};

}  // namespace pipeline
