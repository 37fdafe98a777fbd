#include "pipeline/gamma_slip_accumulator.h"

#include <algorithm>

namespace pipeline {

GammaSlipAccumulator::GammaSlipAccumulator(std::size_t grid_size, double gamma_cut,
                                           bool count_adjacent)
    : gamma_cut_(gamma_cut),
      count_adjacent_(count_adjacent),
      count_difference_(grid_size + 1, 0),
      sum_difference_(grid_size + 1, 0.0) {
  stack_.reserve(64);
}

void GammaSlipAccumulator::accumulate(const StateBlock& block) {
  const std::size_t n = block.size();
  std::int64_t* count = count_difference_.data();
  double* sum = sum_difference_.data();
  const std::int32_t* level = block.level.data();
  const double* gamma_data = block.gamma.data();
  const double gamma_cut = gamma_cut_;
  const bool count_adjacent = count_adjacent_;
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t k = level[i];
    const double gamma = gamma_data[i];
    if (k == 0 || !(gamma > gamma_cut)) continue;
    const std::int64_t state = block.first + static_cast<std::int64_t>(i);
    // The common case: the same level as the previous state, which had no excursion since.
    if (!count_adjacent && !stack_.empty()) {
      Segment& top = stack_.back();
      if (top.end == k && top.state == state - 1) {
        top.state = state;
        top.gamma = gamma;
        continue;
      }
    }
    std::int32_t start = 0;  // first grid point of the top segment
    while (!stack_.empty()) {
      const Segment& top = stack_.back();
      const std::int32_t end = std::min(top.end, k);
      if (count_adjacent || top.state != state - 1) {
        const double strain = gamma - top.gamma;
        count[start] += 1;
        count[end] -= 1;
        sum[start] += strain;
        sum[end] -= strain;
      }
      if (top.end > k) break;  // partly covered: it now starts at k, under the new segment
      start = top.end;
      stack_.pop_back();
      if (start == k) break;
    }
    stack_.push_back(Segment{k, state, gamma});
  }
}

ExcursionSums GammaSlipAccumulator::reduce() const {
  const std::size_t grid_size = count_difference_.size() - 1;
  ExcursionSums sums;
  sums.count.resize(grid_size);
  sums.sum.resize(grid_size);
  std::int64_t count = 0;
  double sum = 0.0;
  for (std::size_t j = 0; j < grid_size; ++j) {
    count += count_difference_[j];
    sum += sum_difference_[j];
    sums.count[j] = count;
    // Where no measurement covers j the running sum is a cancellation residue: make it exact.
    sums.sum[j] = count == 0 ? 0.0 : sum;
  }
  return sums;
}

void GammaSlipAccumulator::reset() {
  stack_.clear();
  std::fill(count_difference_.begin(), count_difference_.end(), 0);
  std::fill(sum_difference_.begin(), sum_difference_.end(), 0.0);
}

}  // namespace pipeline
