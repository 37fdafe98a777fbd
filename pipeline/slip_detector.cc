#include "pipeline/slip_detector.h"

#include <algorithm>
#include <cmath>

namespace pipeline {
namespace {

// Bin edges are computed in log space; a drop within this many decades of an edge is assigned by
// comparing it with the edge itself.
constexpr double kEdgeSlack = 1e-12;

}  // namespace

std::size_t SlipHistogramSpec::bins() const {
  const double decades = std::log10(max / min);
  return static_cast<std::size_t>(std::ceil(decades * bins_per_decade - kEdgeSlack));
}

double SlipHistogramSpec::edge(std::size_t b) const {
  if (b >= bins()) return max;  // the last bin ends at max exactly, even off a decade
  return min * std::pow(10.0, static_cast<double>(b) / bins_per_decade);
}

std::int64_t SlipHistogramSpec::bin(double drop) const {
  const auto n = static_cast<std::int64_t>(bins());
  if (!(drop >= min)) return -1;
  if (drop >= max) return n;
  auto b = static_cast<std::int64_t>(std::floor(std::log10(drop / min) * bins_per_decade));
  b = std::clamp<std::int64_t>(b, 0, n - 1);
  if (b > 0 && drop < edge(static_cast<std::size_t>(b))) --b;
  if (b + 1 < n && drop >= edge(static_cast<std::size_t>(b + 1))) ++b;
  return b;
}

SlipDetector::SlipDetector(double threshold, double gamma_cut, SlipHistogramSpec histogram,
                           std::vector<Slip>* events)
    : threshold_(threshold), gamma_cut_(gamma_cut), spec_(histogram), events_(events) {
  statistics_.histogram.assign(spec_.bins(), 0);
  for (std::size_t b = 0; b <= spec_.bins(); ++b) edges_.push_back(spec_.edge(b));
}

void SlipDetector::record(const Slip& slip, bool in_regime) {
  if (events_ != nullptr) events_->push_back(slip);
  if (!in_regime) return;
  SlipStatistics& s = statistics_;
  ++s.n_slips;
  s.sum_stress_drop += slip.stress_drop;
  if (!std::isnan(slip.energy_drop)) {
    ++s.n_energy;
    s.sum_energy_drop += slip.energy_drop;
  }
  if (!std::isnan(slip.contacts_changed)) {
    ++s.n_contacts;
    s.sum_contacts_changed += slip.contacts_changed;
  }
  // edges_ holds the bins' lower edges and the upper edge of the last; the bin of a drop is the
  // number of lower edges <= drop, less one (the same answer as spec_.bin(), without logarithms).
  const auto above = std::upper_bound(edges_.begin(), edges_.end(), slip.stress_drop);
  if (above == edges_.begin()) {
    ++s.below_histogram;
  } else if (above == edges_.end()) {
    ++s.above_histogram;
  } else {
    ++s.histogram[static_cast<std::size_t>(above - edges_.begin() - 1)];
  }
}

void SlipDetector::accumulate(const StateBlock& block) {
  const std::size_t n = block.size();
  if (n == 0) return;
  const bool has_energy = !block.energy.empty();
  const bool has_contacts = !block.contacts_changed.empty();
  std::size_t i = 0;
  if (!has_previous_) {
    has_previous_ = true;
    previous_gamma_ = block.gamma[0];
    previous_mu_ = block.mu[0];
    previous_energy_ = has_energy ? block.energy[0] : 0.0;
    i = 1;
  }
  if (std::isnan(first_regime_gamma_)) {
    for (std::size_t m = 0; m < n; ++m) {
      if (block.gamma[m] > gamma_cut_) {
        first_regime_gamma_ = block.gamma[m];
        break;
      }
    }
  }
  // Pass 1 finds the drops, reading mu only; pass 2 reads the other columns at the drops, with
  // independent loads (slips are sparse: fetching their rows one by one inside pass 1 would
  // stall it on every slip).
  const double* mu = block.mu.data();
  const double threshold = threshold_;
  drops_.clear();
  double previous_mu = previous_mu_;
  for (; i < n; ++i) {
    if (previous_mu - mu[i] > threshold) drops_.push_back(static_cast<std::uint32_t>(i));
    previous_mu = mu[i];
  }
  for (const std::uint32_t d : drops_) {
    const bool at_start = d == 0;
    Slip slip;
    slip.state = block.first + static_cast<std::int64_t>(d);
    slip.gamma = block.gamma[d];
    slip.stress_drop = (at_start ? previous_mu_ : mu[d - 1]) - mu[d];
    if (has_energy) {
      slip.energy_drop = (at_start ? previous_energy_ : block.energy[d - 1]) - block.energy[d];
    }
    if (has_contacts) slip.contacts_changed = block.contacts_changed[d];
    const double gamma_before = at_start ? previous_gamma_ : block.gamma[d - 1];
    record(slip, gamma_before > gamma_cut_);
  }
  previous_mu_ = previous_mu;
  previous_gamma_ = block.gamma[n - 1];
  if (has_energy) previous_energy_ = block.energy[n - 1];
  last_gamma_ = block.gamma[n - 1];
}

SlipStatistics SlipDetector::reduce() const {
  SlipStatistics s = statistics_;
  s.strain_span = std::isnan(first_regime_gamma_) ? 0.0 : last_gamma_ - first_regime_gamma_;
  return s;
}

void SlipDetector::reset() {
  statistics_ = SlipStatistics{};
  statistics_.histogram.assign(spec_.bins(), 0);
  has_previous_ = false;
  first_regime_gamma_ = std::numeric_limits<double>::quiet_NaN();
  last_gamma_ = std::numeric_limits<double>::quiet_NaN();
}

}  // namespace pipeline
