// ContactsAccumulator: the excess contact number Delta Z / Z_iso of a run, overall and against
// strain (Thompson and Clark, Fig. 2).
//
//   Delta Z / Z_iso = (Z - Z_iso) / Z_iso,   Z_iso = 2 (d (N - N_r) - d + 1) / (N - N_r)
//
// with Z the contact number once rattlers are removed (both as the run file records them). The
// run mean is over all its states (the paper finds no trend with strain); the strain profile
// averages the states in bins [b w, (b + 1) w) of width w = contacts_gamma_bin. States with
// Z_iso <= 0 (no non-rattler left) have no ratio and are counted apart. The profile has at most
// kMaxBins bins; states beyond them count in the run mean only.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "pipeline/state_block.h"

namespace pipeline {

struct ContactStatistics {
  std::int64_t n_states = 0;  // states with a ratio
  double sum = 0.0;           // of Delta Z / Z_iso
  std::int64_t n_undefined = 0;
  double bin_width = 0.0;
  std::vector<std::int64_t> bin_count;  // states per strain bin
  std::vector<double> bin_sum;
};

class ContactsAccumulator {
 public:
  // bin_width > 0.
  explicit ContactsAccumulator(double bin_width);

  static constexpr std::size_t kMaxBins = 1 << 20;

  // A block without z is ignored.
  void accumulate(const StateBlock& block);
  ContactStatistics reduce() const;
  void reset();

 private:
  ContactStatistics statistics_;
};

}  // namespace pipeline
