// GammaMsAccumulator: gamma_ms(mu), the strain to the first state with stress ratio >= mu.
//
//   gamma_ms(mu_j) = gamma_i for the smallest i with mu_i >= mu_j
//
// (Thompson and Clark, Fig. 1c, the first arrow: the initial strain needed to find the first
// mechanically stable state at mu.) The strain is the run's own shear_strain, measured from the
// prepared state at gamma = 0, and every state counts, not only the slip regime. A run that never
// reaches mu_j is censored at its last strain: it has no gamma_ms(mu_j), and the ensemble counts
// it as censored instead of averaging it in.
//
// Since "reached" is a prefix of the grid (reaching mu_j reaches every smaller grid point), one
// running maximum of the level suffices: O(states + grid points).
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "pipeline/state_block.h"

namespace pipeline {

struct FirstReach {
  // [grid points]; gamma_ms[j] for j < n_reached, NaN (censored) for the rest.
  std::vector<double> gamma_ms;
  std::int32_t n_reached = 0;
  // The strain of the last state: censored grid points are known to need more than this.
  double censoring_gamma = std::numeric_limits<double>::quiet_NaN();
};

class GammaMsAccumulator {
 public:
  explicit GammaMsAccumulator(std::size_t grid_size);

  void accumulate(const StateBlock& block);
  FirstReach reduce() const;
  void reset();

 private:
  std::vector<double> gamma_ms_;
  std::int32_t max_level_ = 0;
  double last_gamma_ = std::numeric_limits<double>::quiet_NaN();
};

}  // namespace pipeline
