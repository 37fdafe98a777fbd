// RunAnalysis: every per-run measurement of one run, fed a block of states at a time.
//
// It computes the MuGrid level of each state once per block and hands the block to the
// accumulators: F (FractionAboveAccumulator), gamma_ms (GammaMsAccumulator), gamma_slip
// (GammaSlipAccumulator), slips (SlipDetector) and, when the run records contacts, Delta Z / Z_iso
// (ContactsAccumulator). Each costs O(states + grid points) per run (O(states log grid points) for
// a non-uniform explicit grid), so a 200-point grid costs about what a 2-point grid does.
//
// Memory is independent of the run length: the accumulators keep arrays over the grid (and over
// strain bins for contacts), never over states.
//
// Not here: where the states come from (RunReader) or averaging over runs (ensemble.h).
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "pipeline/contacts_accumulator.h"
#include "pipeline/fraction_above_accumulator.h"
#include "pipeline/gamma_ms_accumulator.h"
#include "pipeline/gamma_slip_accumulator.h"
#include "pipeline/mu_grid.h"
#include "pipeline/slip_detector.h"
#include "pipeline/state_block.h"

namespace pipeline {

// The settings of one run's analysis (AnalysisSettings with the slip threshold resolved).
struct RunAnalysisSettings {
  double gamma_cut = 0.5;
  double slip_threshold = 1e-5;
  bool count_adjacent = false;
  SlipHistogramSpec slip_histogram;
  double contacts_gamma_bin = 0.01;
};

// Everything measured on one run, on the grid it was analysed with.
struct RunMeasures {
  std::int64_t n_states = 0;
  double gamma_first = std::numeric_limits<double>::quiet_NaN();
  double gamma_last = std::numeric_limits<double>::quiet_NaN();
  FractionCounts fraction;
  FirstReach first_reach;
  ExcursionSums excursions;
  SlipStatistics slips;
  bool has_contacts = false;
  ContactStatistics contacts;
};

class RunAnalysis {
 public:
  // `grid` must outlive the analysis. `slip_events`, if given, receives every slip.
  RunAnalysis(const MuGrid& grid, const RunAnalysisSettings& settings,
              std::vector<Slip>* slip_events = nullptr);

  // The block's `level` may be empty (it is then computed here) or hold the levels on this
  // grid. Blocks come in order; block.first must equal the number of states seen so far.
  void accumulate(const StateBlock& block);
  RunMeasures reduce() const;
  void reset();

 private:
  const MuGrid& grid_;
  RunAnalysisSettings settings_;
  std::vector<std::int32_t> levels_;
  std::int64_t n_states_ = 0;
  double gamma_first_ = std::numeric_limits<double>::quiet_NaN();
  double gamma_last_ = std::numeric_limits<double>::quiet_NaN();
  bool has_contacts_ = false;
  FractionAboveAccumulator fraction_;
  GammaMsAccumulator first_reach_;
  GammaSlipAccumulator excursions_;
  SlipDetector slips_;
  ContactsAccumulator contacts_;
};

}  // namespace pipeline
