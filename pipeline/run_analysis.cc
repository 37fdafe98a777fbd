#include "pipeline/run_analysis.h"

#include <cassert>

namespace pipeline {

RunAnalysis::RunAnalysis(const MuGrid& grid, const RunAnalysisSettings& settings,
                         std::vector<Slip>* slip_events)
    : grid_(grid),
      settings_(settings),
      fraction_(grid.size(), settings.gamma_cut),
      first_reach_(grid.size()),
      excursions_(grid.size(), settings.gamma_cut, settings.count_adjacent),
      slips_(settings.slip_threshold, settings.gamma_cut, settings.slip_histogram, slip_events),
      contacts_(settings.contacts_gamma_bin) {}

void RunAnalysis::accumulate(const StateBlock& block) {
  assert(block.first == n_states_);
  const std::size_t n = block.size();
  if (n == 0) return;
  StateBlock indexed = block;
  if (indexed.level.empty()) {
    if (levels_.size() < n) levels_.resize(n);
    grid_.levels(block.mu, std::span<std::int32_t>(levels_.data(), n));
    indexed.level = std::span<const std::int32_t>(levels_.data(), n);
  }
  assert(indexed.level.size() == n && indexed.mu.size() == n);
  if (n_states_ == 0) gamma_first_ = block.gamma[0];
  gamma_last_ = block.gamma[n - 1];
  n_states_ += static_cast<std::int64_t>(n);
  has_contacts_ = has_contacts_ || !block.z.empty();

  fraction_.accumulate(indexed);
  first_reach_.accumulate(indexed);
  excursions_.accumulate(indexed);
  slips_.accumulate(indexed);
  contacts_.accumulate(indexed);
}

RunMeasures RunAnalysis::reduce() const {
  RunMeasures m;
  m.n_states = n_states_;
  m.gamma_first = gamma_first_;
  m.gamma_last = gamma_last_;
  m.fraction = fraction_.reduce();
  m.first_reach = first_reach_.reduce();
  m.excursions = excursions_.reduce();
  m.slips = slips_.reduce();
  m.has_contacts = has_contacts_;
  m.contacts = contacts_.reduce();
  return m;
}

void RunAnalysis::reset() {
  n_states_ = 0;
  gamma_first_ = gamma_last_ = std::numeric_limits<double>::quiet_NaN();
  has_contacts_ = false;
  fraction_.reset();
  first_reach_.reset();
  excursions_.reset();
  slips_.reset();
  contacts_.reset();
}

}  // namespace pipeline
