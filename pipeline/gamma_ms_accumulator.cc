#include "pipeline/gamma_ms_accumulator.h"

#include <algorithm>

namespace pipeline {

GammaMsAccumulator::GammaMsAccumulator(std::size_t grid_size)
    : gamma_ms_(grid_size, std::numeric_limits<double>::quiet_NaN()) {}

void GammaMsAccumulator::accumulate(const StateBlock& block) {
  const std::size_t n = block.size();
  if (n == 0) return;
  std::int32_t max_level = max_level_;
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t k = block.level[i];
    if (k > max_level) {
      std::fill(gamma_ms_.begin() + max_level, gamma_ms_.begin() + k, block.gamma[i]);
      max_level = k;
    }
  }
  max_level_ = max_level;
  last_gamma_ = block.gamma[n - 1];
}

FirstReach GammaMsAccumulator::reduce() const {
  return FirstReach{gamma_ms_, max_level_, last_gamma_};
}

void GammaMsAccumulator::reset() {
  std::fill(gamma_ms_.begin(), gamma_ms_.end(), std::numeric_limits<double>::quiet_NaN());
  max_level_ = 0;
  last_gamma_ = std::numeric_limits<double>::quiet_NaN();
}

}  // namespace pipeline
