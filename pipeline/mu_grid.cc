#include "pipeline/mu_grid.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>

namespace pipeline {
namespace {

// A range's last point may fall short of max by this fraction of a step (rounding of max/step).
constexpr double kRangeEndTolerance = 1e-9;
// A list counts as uniform (level() in O(1)) when every value is within this fraction of a step
// of its place on the uniform lattice; level() relies on it being at most a quarter.
constexpr double kUniformTolerance = 1e-3;
// ... and a lattice grid (level() without lookups away from ties) when within this fraction.
constexpr double kLatticeTolerance = 1e-9;

// The double nearest the 12-significant-digit decimal of x: grid points print as typed.
double round_decimal(double x) {
  char text[32];
  std::snprintf(text, sizeof text, "%.12g", x);
  return std::strtod(text, nullptr);
}

}  // namespace

MuGrid::MuGrid() : MuGrid(range(0.0, 0.2, 0.001)) {}

MuGrid::MuGrid(std::vector<double> values) : values_(std::move(values)) {
  const std::size_t n = values_.size();
  size_ = static_cast<std::int32_t>(n);
  size_as_double_ = static_cast<double>(n);
  padded_.reserve(n + 2);
  padded_.push_back(-std::numeric_limits<double>::infinity());
  padded_.insert(padded_.end(), values_.begin(), values_.end());
  padded_.push_back(std::numeric_limits<double>::infinity());
  if (n == 1) {
    uniform_ = true;
    lattice_ = false;
    origin_ = values_[0];
    inverse_step_ = 1.0;
    return;
  }
  const double step = (values_.back() - values_.front()) / static_cast<double>(n - 1);
  uniform_ = step > 0.0;
  lattice_ = uniform_;
  for (std::size_t j = 0; j < n && uniform_; ++j) {
    const double deviation =
        std::abs(values_[j] - (values_.front() + static_cast<double>(j) * step));
    uniform_ = deviation <= kUniformTolerance * step;
    lattice_ = lattice_ && deviation <= kLatticeTolerance * step;
  }
  lattice_ = lattice_ && uniform_;
  if (uniform_) {
    origin_ = values_.front();
    inverse_step_ = 1.0 / step;
  }
}

MuGrid MuGrid::range(double min, double max, double step) {
  if (!std::isfinite(min) || !std::isfinite(max) || !std::isfinite(step)) {
    throw std::invalid_argument("mu range: mu_min, mu_max and mu_step must be finite");
  }
  if (!(step > 0.0)) throw std::invalid_argument("mu range: mu_step must be > 0");
  if (max < min) throw std::invalid_argument("mu range: mu_max must be >= mu_min");
  const double span = (max - min) / step;
  if (span + 1.0 > static_cast<double>(kMaxPoints)) {
    throw std::invalid_argument("mu range: more than " + std::to_string(kMaxPoints) +
                                " points; increase mu_step");
  }
  const auto n = static_cast<std::size_t>(std::floor(span + kRangeEndTolerance)) + 1;
  std::vector<double> values(n);
  for (std::size_t j = 0; j < n; ++j) {
    values[j] = round_decimal(min + static_cast<double>(j) * step);
  }
  return MuGrid(std::move(values));
}

MuGrid MuGrid::list(std::vector<double> values) {
  if (values.empty()) throw std::invalid_argument("mu_list: must not be empty");
  if (values.size() > kMaxPoints) {
    throw std::invalid_argument("mu_list: more than " + std::to_string(kMaxPoints) + " values");
  }
  for (std::size_t j = 0; j < values.size(); ++j) {
    if (!std::isfinite(values[j])) throw std::invalid_argument("mu_list: values must be finite");
    if (j > 0 && !(values[j] > values[j - 1])) {
      throw std::invalid_argument("mu_list: values must be strictly increasing");
    }
  }
  return MuGrid(std::move(values));
}

std::int32_t MuGrid::level_by_search(double x) const {
  return static_cast<std::int32_t>(std::upper_bound(values_.begin(), values_.end(), x) -
                                   values_.begin());
}

void MuGrid::levels(std::span<const double> x, std::span<std::int32_t> out) const {
  assert(x.size() == out.size());
  for (std::size_t i = 0; i < x.size(); ++i) out[i] = level(x[i]);
}

}  // namespace pipeline
