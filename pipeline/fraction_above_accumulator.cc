#include "pipeline/fraction_above_accumulator.h"

#include <algorithm>

namespace pipeline {

FractionAboveAccumulator::FractionAboveAccumulator(std::size_t grid_size, double gamma_cut)
    : gamma_cut_(gamma_cut), histogram_(grid_size + 1, 0) {}

void FractionAboveAccumulator::accumulate(const StateBlock& block) {
  const std::size_t n = block.size();
  const double* gamma = block.gamma.data();
  const std::int32_t* level = block.level.data();
  std::int64_t* histogram = histogram_.data();
  const double gamma_cut = gamma_cut_;
  for (std::size_t i = 0; i < n; ++i) {
    if (gamma[i] > gamma_cut) ++histogram[level[i]];
  }
}

FractionCounts FractionAboveAccumulator::reduce() const {
  const std::size_t grid_size = histogram_.size() - 1;
  FractionCounts counts;
  counts.n_at_or_above.assign(grid_size, 0);
  // A state of level k is at or above mu_j for every j < k.
  std::int64_t above = 0;
  for (std::size_t k = grid_size; k > 0; --k) {
    above += histogram_[k];
    counts.n_at_or_above[k - 1] = above;
  }
  counts.n_states = above + histogram_[0];
  return counts;
}

void FractionAboveAccumulator::reset() { std::fill(histogram_.begin(), histogram_.end(), 0); }

}  // namespace pipeline
