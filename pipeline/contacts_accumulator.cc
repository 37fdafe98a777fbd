#include "pipeline/contacts_accumulator.h"

#include <cmath>

namespace pipeline {

ContactsAccumulator::ContactsAccumulator(double bin_width) { statistics_.bin_width = bin_width; }

void ContactsAccumulator::accumulate(const StateBlock& block) {
  if (block.z.empty()) return;
  ContactStatistics& s = statistics_;
  const double inverse_width = 1.0 / s.bin_width;
  for (std::size_t i = 0; i < block.size(); ++i) {
    const double z_iso = block.z_iso[i];
    if (!(z_iso > 0.0)) {
      ++s.n_undefined;
      continue;
    }
    const double excess = (block.z[i] - z_iso) / z_iso;
    ++s.n_states;
    s.sum += excess;
    const double position = std::floor(block.gamma[i] * inverse_width);
    if (!(position < static_cast<double>(kMaxBins))) continue;
    const auto b = static_cast<std::size_t>(position > 0.0 ? position : 0.0);
    if (b >= s.bin_count.size()) {
      s.bin_count.resize(b + 1, 0);
      s.bin_sum.resize(b + 1, 0.0);
    }
    ++s.bin_count[b];
    s.bin_sum[b] += excess;
  }
}

ContactStatistics ContactsAccumulator::reduce() const { return statistics_; }

void ContactsAccumulator::reset() {
  const double width = statistics_.bin_width;
  statistics_ = ContactStatistics{};
  statistics_.bin_width = width;
}

}  // namespace pipeline
