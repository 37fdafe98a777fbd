// GammaSlipAccumulator: gamma_slip(mu), the strains between successive slip-regime states at or
// above mu (Thompson and Clark, Fig. 1c, the arrows after the first).
//
// For each grid point mu_j, take the slip-regime states (gamma > gamma_cut) with mu >= mu_j in
// order, i_1 < i_2 < ...; each successive pair gives one measurement gamma_{i_{m+1}} - gamma_{i_m},
// the strain length of an excursion below mu_j. The stretch before the first such state and after
// the last one are not measurements (their ends are unknown).
//
// NOTE: successive states one strain step apart (i_{m+1} = i_m + 1) have no excursion below mu_j
// between them. By default they are not measurements (count_adjacent = false): gamma_slip is then
// the length of excursions below mu, as DESIGN.md section 4 defines it, and does not fill up with
// d_gamma wherever mu stays above mu_j. count_adjacent = true counts them, each contributing
// d_gamma (the strain between the two states).
//
// Algorithm. Let last_j be the latest state at or above mu_j. A state of level k sets last_j for
// all j < k, and last_j is non-increasing in j, so the last_j form a staircase of segments of
// equal value, kept on a stack (lowest j on top). A new state of level k pops the segments it
// covers and adds one measurement to each grid point j < k that has a last_j, as a range update
// on difference arrays (O(1) per segment). Each state pushes one segment and each pop removes one,
// so a run costs O(states + grid points) in total, independent of how many grid points each state
// passes.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "pipeline/state_block.h"

namespace pipeline {

// Sums of one run: gamma_slip measurements per grid point.
struct ExcursionSums {
  std::vector<std::int64_t> count;  // [grid points]
  std::vector<double> sum;          // [grid points], sum of the strains
};

class GammaSlipAccumulator {
 public:
  GammaSlipAccumulator(std::size_t grid_size, double gamma_cut, bool count_adjacent);

  void accumulate(const StateBlock& block);
  ExcursionSums reduce() const;
  void reset();

 private:
  // Grid points [previous segment's end (0 for the top), end) last reached at `state`.
  struct Segment {
    std::int32_t end;
    std::int64_t state;
    double gamma;
  };

  double gamma_cut_;
  bool count_adjacent_;
  std::vector<std::int64_t> count_difference_;  // [grid points + 1]
  std::vector<double> sum_difference_;          // [grid points + 1]
  // Segments [0, depth_); the top, stack_[depth_ - 1], starts at grid point 0.
  std::vector<Segment> stack_;  // [grid points + 1]
  std::size_t depth_ = 0;
  // Range additions starting at grid point 0, kept out of the arrays (see accumulate()).
  std::int64_t count_at_zero_ = 0;
  double sum_at_zero_ = 0.0;
};

}  // namespace pipeline
