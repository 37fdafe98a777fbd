// SlipDetector: finds slips, the drops of the stress ratio between consecutive states, and keeps
// their statistics.
//
// A slip is a pair of consecutive states (i - 1, i) with mu_{i-1} - mu_i > threshold. Each slip
// has a strain (gamma_i, the first state after the drop), a stress drop mu_{i-1} - mu_i, an
// energy drop U_{i-1} - U_i (when the energy is recorded; it can be negative, since the box
// changes at fixed pressure) and, when recorded, the contacts changed, made + broken in step i.
//
// NOTE: the threshold separates slips from the relaxation's noise in mu: consecutive states
// differ by about the force tolerance even on an elastic branch (docs/pipeline.md). The default
// is kSlipThresholdPerForceTol times the run's relax.force_tol (AnalysisSettings).
//
// Statistics count slips whose first state is in the slip regime (gamma_{i-1} > gamma_cut), over
// the strain the regime spans: the number of slips, sums of the drops, and a histogram of the
// stress drops in logarithmic bins. Every slip, in either regime, can also be handed to a
// caller's list (tests, event tables). Memory is bounded: the detector keeps one previous state.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "pipeline/state_block.h"

namespace pipeline {

// Logarithmic bins of stress drops: bins_per_decade bins per factor 10 from min to max.
struct SlipHistogramSpec {
  double min = 1e-6;
  double max = 1.0;
  int bins_per_decade = 10;

  std::size_t bins() const;
  // Lower edge of bin b (upper edge of bin b - 1); edge(bins()) = max.
  double edge(std::size_t b) const;
  // Bin of `drop`, or -1 below min, bins() at or above max.
  std::int64_t bin(double drop) const;

  bool operator==(const SlipHistogramSpec&) const = default;
};

struct Slip {
  std::int64_t state = 0;  // index of the state after the drop
  double gamma = 0.0;
  double stress_drop = 0.0;
  double energy_drop = std::numeric_limits<double>::quiet_NaN();       // NaN if not recorded
  double contacts_changed = std::numeric_limits<double>::quiet_NaN();  // NaN if not recorded
};

struct SlipStatistics {
  std::int64_t n_slips = 0;  // in the slip regime
  double strain_span = 0.0;  // strain from the first slip-regime state to the last state
  double sum_stress_drop = 0.0;
  std::int64_t n_energy = 0;  // slips with a recorded energy drop
  double sum_energy_drop = 0.0;
  std::int64_t n_contacts = 0;  // slips with recorded contact changes
  double sum_contacts_changed = 0.0;
  std::vector<std::int64_t> histogram;  // [spec.bins()], stress drops
  std::int64_t below_histogram = 0;
  std::int64_t above_histogram = 0;
};

class SlipDetector {
 public:
  // threshold >= 0. `events`, if given, receives every slip in order and must outlive the
  // detector.
  SlipDetector(double threshold, double gamma_cut, SlipHistogramSpec histogram,
               std::vector<Slip>* events = nullptr);

  void accumulate(const StateBlock& block);
  SlipStatistics reduce() const;
  void reset();

 private:
  void record(const Slip& slip, bool in_regime);

  double threshold_;
  double gamma_cut_;
  SlipHistogramSpec spec_;
  std::vector<Slip>* events_;

  std::vector<double> edges_;         // [bins + 1]
  std::vector<std::uint32_t> drops_;  // the current block's slips, reused
  SlipStatistics statistics_;
  bool has_previous_ = false;
  double previous_gamma_ = 0.0;
  double previous_mu_ = 0.0;
  double previous_energy_ = 0.0;
  double first_regime_gamma_ = std::numeric_limits<double>::quiet_NaN();
  double last_gamma_ = std::numeric_limits<double>::quiet_NaN();
};

}  // namespace pipeline
