// FractionAboveAccumulator: F(mu), the fraction of slip-regime states with stress ratio >= mu.
//
//   F(mu_j) = #{ i : gamma_i > gamma_cut and mu_i >= mu_j } / #{ i : gamma_i > gamma_cut }
//
// (Thompson and Clark, the cumulative distribution of states "above mu" in the slip regime;
// gamma_cut = 0.5 in the paper.) One pass keeps a histogram of the states' grid levels; reduce()
// turns it into counts per grid point with a suffix sum, so the cost is O(states + grid points)
// whatever the grid size.
//
// Not here: the ensemble mean over runs and its error (ensemble.h).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "pipeline/state_block.h"

namespace pipeline {

// Counts of one run. F(mu_j) = n_at_or_above[j] / n_states; undefined when n_states == 0.
struct FractionCounts {
  std::int64_t n_states = 0;                // slip-regime states
  std::vector<std::int64_t> n_at_or_above;  // [grid points]

  bool operator==(const FractionCounts&) const = default;
};

class FractionAboveAccumulator {
 public:
  FractionAboveAccumulator(std::size_t grid_size, double gamma_cut);

  void accumulate(const StateBlock& block);
  FractionCounts reduce() const;
  void reset();

 private:
  double gamma_cut_;
  std::vector<std::int64_t> histogram_;  // [grid points + 1], states by level
};

}  // namespace pipeline
