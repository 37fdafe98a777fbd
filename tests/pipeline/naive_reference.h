// Naive reference implementations of the per-run measurements, straight from the definitions:
// O(states x grid points), written for clarity, used only to check the accumulators.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace pipeline::testing {

struct Series {
  std::vector<double> gamma;
  std::vector<double> mu;
  std::vector<double> energy;            // may be empty
  std::vector<double> contacts_changed;  // may be empty
};

struct NaiveMeasures {
  std::int64_t n_slip_states = 0;
  std::vector<std::int64_t> n_at_or_above;
  std::vector<double> gamma_ms;  // NaN when never reached
  std::vector<std::int64_t> slip_count;
  std::vector<double> slip_sum;
};

inline NaiveMeasures naive_measures(const Series& s, const std::vector<double>& grid,
                                    double gamma_cut, bool count_adjacent) {
  const std::size_t n = s.gamma.size();
  NaiveMeasures m;
  for (std::size_t i = 0; i < n; ++i) m.n_slip_states += s.gamma[i] > gamma_cut ? 1 : 0;
  for (const double mu : grid) {
    // F: slip-regime states at or above mu.
    std::int64_t above = 0;
    for (std::size_t i = 0; i < n; ++i) above += (s.gamma[i] > gamma_cut && s.mu[i] >= mu) ? 1 : 0;
    m.n_at_or_above.push_back(above);
    // gamma_ms: the first state at or above mu, from the start of the run.
    double first = std::numeric_limits<double>::quiet_NaN();
    for (std::size_t i = 0; i < n; ++i) {
      if (s.mu[i] >= mu) {
        first = s.gamma[i];
        break;
      }
    }
    m.gamma_ms.push_back(first);
    // gamma_slip: successive slip-regime states at or above mu.
    std::int64_t count = 0;
    double sum = 0.0;
    std::int64_t previous = -1;
    for (std::size_t i = 0; i < n; ++i) {
      if (!(s.gamma[i] > gamma_cut) || !(s.mu[i] >= mu)) continue;
      const auto index = static_cast<std::int64_t>(i);
      if (previous >= 0 && (count_adjacent || index - previous > 1)) {
        ++count;
        sum += s.gamma[i] - s.gamma[static_cast<std::size_t>(previous)];
      }
      previous = index;
    }
    m.slip_count.push_back(count);
    m.slip_sum.push_back(sum);
  }
  return m;
}

struct NaiveSlip {
  std::int64_t state;
  double gamma;
  double stress_drop;
  double energy_drop;
  bool in_regime;
};

inline std::vector<NaiveSlip> naive_slips(const Series& s, double threshold, double gamma_cut) {
  std::vector<NaiveSlip> slips;
  for (std::size_t i = 1; i < s.gamma.size(); ++i) {
    const double drop = s.mu[i - 1] - s.mu[i];
    if (drop > threshold) {
      slips.push_back({static_cast<std::int64_t>(i), s.gamma[i], drop,
                       s.energy.empty() ? std::numeric_limits<double>::quiet_NaN()
                                        : s.energy[i - 1] - s.energy[i],
                       s.gamma[i - 1] > gamma_cut});
    }
  }
  return slips;
}

}  // namespace pipeline::testing
