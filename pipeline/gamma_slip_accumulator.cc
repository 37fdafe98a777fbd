#include "pipeline/gamma_slip_accumulator.h"

#include <algorithm>
#include <cassert>

namespace pipeline {

GammaSlipAccumulator::GammaSlipAccumulator(std::size_t grid_size, double gamma_cut,
                                           bool count_adjacent)
    : gamma_cut_(gamma_cut),
      count_adjacent_(count_adjacent),
      count_difference_(grid_size + 1, 0),
      sum_difference_(grid_size + 1, 0.0),
      stack_(grid_size + 1) {}

void GammaSlipAccumulator::accumulate(const StateBlock& block) {
  const std::size_t n = block.size();
  std::int64_t* count = count_difference_.data();
  double* sum = sum_difference_.data();
  const std::int32_t* level = block.level.data();
  const double* gamma_data = block.gamma.data();
  const double gamma_cut = gamma_cut_;
  const bool count_adjacent = count_adjacent_;
  // The top segment always starts at grid point 0: its additions at index 0 stay in registers
  // (a chain of read-modify-writes on count[0] and sum[0] would serialise the loop). They are
  // kept apart from the arrays across blocks, so the order of additions, and so the sums, do not
  // depend on where blocks are cut.
  std::int64_t count_at_zero = count_at_zero_;
  double sum_at_zero = sum_at_zero_;
  // The stack lives in a buffer of grid size + 1 (segment ends are distinct grid points, so it
  // never holds more), addressed by a local depth: no reallocation, nothing to reload.
  Segment* stack = stack_.data();
  std::size_t depth = depth_;
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t k = level[i];
    const double gamma = gamma_data[i];
    if (k == 0 || !(gamma > gamma_cut)) continue;
    const std::int64_t state = block.first + static_cast<std::int64_t>(i);
    // The common case: the same level as the previous state, which had no excursion since.
    if (!count_adjacent && depth > 0) {
      Segment& top = stack[depth - 1];
      if (top.end == k && top.state == state - 1) {
        top.state = state;
        top.gamma = gamma;
        continue;
      }
    }
    std::int32_t start = 0;  // first grid point of the top segment
    while (depth > 0) {
      const Segment& top = stack[depth - 1];
      const std::int32_t end = std::min(top.end, k);
      if (count_adjacent || top.state != state - 1) {
        const double strain = gamma - top.gamma;
        if (start == 0) {
          count_at_zero += 1;
          sum_at_zero += strain;
        } else {
          count[start] += 1;
          sum[start] += strain;
        }
        count[end] -= 1;
        sum[end] -= strain;
      }
      if (top.end > k) break;  // partly covered: it now starts at k, under the new segment
      start = top.end;
      --depth;
      if (start == k) break;
    }
    assert(depth < stack_.size());
    stack[depth++] = Segment{k, state, gamma};
  }
  depth_ = depth;
  count_at_zero_ = count_at_zero;
  sum_at_zero_ = sum_at_zero;
}

ExcursionSums GammaSlipAccumulator::reduce() const {
  const std::size_t grid_size = count_difference_.size() - 1;
  ExcursionSums sums;
  sums.count.resize(grid_size);
  sums.sum.resize(grid_size);
  // Index 0 of the arrays is never written: grid point 0 is covered only by top segments.
  std::int64_t count = count_at_zero_;
  double sum = sum_at_zero_;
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
  depth_ = 0;
  count_at_zero_ = 0;
  sum_at_zero_ = 0.0;
  std::fill(count_difference_.begin(), count_difference_.end(), 0);
  std::fill(sum_difference_.begin(), sum_difference_.end(), 0.0);
}

}  // namespace pipeline
