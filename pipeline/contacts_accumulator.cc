#include "pipeline/contacts_accumulator.h"

#include <cmath>

namespace pipeline {

ContactsAccumulator::ContactsAccumulator(double bin_width) { statistics_.bin_width = bin_width; }

void ContactsAccumulator::accumulate(const StateBlock& block) {
  if (block.z.empty()) return;
  ContactStatistics& s = statistics_;
  const double inverse_width = 1.0 / s.bin_width;
  const double* z = block.z.data();
  const double* z_iso = block.z_iso.data();
  const double* gamma = block.gamma.data();
  // The running sums live in registers, a strain bin's while the states stay in it (the common
  // case). They continue the stored sums, so the additions, and the results, do not depend on
  // where blocks are cut.
  std::int64_t n_states = s.n_states;
  std::int64_t n_undefined = s.n_undefined;
  double sum = s.sum;
  std::size_t bin = kMaxBins;  // none yet
  std::int64_t bin_count = 0;
  double bin_sum = 0.0;
  const auto flush_bin = [&] {
    if (bin == kMaxBins) return;
    s.bin_count[bin] = bin_count;
    s.bin_sum[bin] = bin_sum;
  };
  const auto enter_bin = [&](std::size_t b) {
    if (b >= s.bin_count.size()) {
      s.bin_count.resize(b + 1, 0);
      s.bin_sum.resize(b + 1, 0.0);
    }
    bin = b;
    bin_count = s.bin_count[b];
    bin_sum = s.bin_sum[b];
  };
  for (std::size_t i = 0; i < block.size(); ++i) {
    if (!(z_iso[i] > 0.0)) {
      ++n_undefined;
      continue;
    }
    const double excess = (z[i] - z_iso[i]) / z_iso[i];
    ++n_states;
    sum += excess;
    // Truncation is floor for the non-negative strains of a run (a negative one goes to bin 0).
    const double position = gamma[i] * inverse_width;
    if (!(position < static_cast<double>(kMaxBins))) continue;
    const auto b = static_cast<std::size_t>(position > 0.0 ? position : 0.0);
    if (b != bin) {
      flush_bin();
      enter_bin(b);
    }
    ++bin_count;
    bin_sum += excess;
  }
  flush_bin();
  s.n_states = n_states;
  s.n_undefined = n_undefined;
  s.sum = sum;
}

ContactStatistics ContactsAccumulator::reduce() const { return statistics_; }

void ContactsAccumulator::reset() {
  const double width = statistics_.bin_width;
  statistics_ = ContactStatistics{};
  statistics_.bin_width = width;
}

}  // namespace pipeline
