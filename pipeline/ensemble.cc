#include "pipeline/ensemble.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace pipeline {

double linear_size(const EnsembleKey& key) {
  return std::pow(static_cast<double>(key.N), 1.0 / key.dimension);
}

namespace {

void aggregate_group(const EnsembleKey& key, const std::vector<const RunResult*>& runs,
                     const MuGrid& grid, const SlipHistogramSpec& histogram, EnsembleTables& out) {
  const std::size_t n_mu = grid.size();
  EnsembleSummary summary;
  summary.key = key;
  summary.n_runs = static_cast<std::int64_t>(runs.size());
  for (const RunResult* run : runs) {
    summary.n_states += run->measures.n_states;
    summary.n_with_contacts += run->measures.has_contacts && run->measures.contacts.n_states > 0;
  }

  std::vector<double> values;
  std::vector<double> sums;
  std::vector<double> counts;
  values.reserve(runs.size());
  sums.reserve(runs.size());
  counts.reserve(runs.size());

  for (std::size_t j = 0; j < n_mu; ++j) {
    // F(mu_j).
    values.clear();
    FractionRow f;
    f.key = key;
    f.mu = grid[j];
    for (const RunResult* run : runs) {
      const FractionCounts& c = run->measures.fraction;
      if (c.n_states == 0) continue;
      values.push_back(static_cast<double>(c.n_at_or_above[j]) / static_cast<double>(c.n_states));
      f.n_states += c.n_states;
    }
    f.F = mean_over_runs(values);
    out.fraction.push_back(f);

    // gamma_ms(mu_j), censored runs apart.
    values.clear();
    StrainRow ms;
    ms.key = key;
    ms.mu = grid[j];
    for (const RunResult* run : runs) {
      const double g = run->measures.first_reach.gamma_ms[j];
      if (std::isnan(g)) {
        ++ms.n_censored;
      } else {
        values.push_back(g);
      }
    }
    ms.strain = mean_over_runs(values);
    ms.n_meas = ms.strain.n;
    if (ms.n_censored > 0) {
      ++summary.censored_mu_points;
      summary.max_censored_runs = std::max(summary.max_censored_runs, ms.n_censored);
    }
    out.gamma_ms.push_back(ms);

    // gamma_slip(mu_j), pooled over the runs with at least one measurement.
    sums.clear();
    counts.clear();
    StrainRow slip;
    slip.key = key;
    slip.mu = grid[j];
    for (const RunResult* run : runs) {
      const ExcursionSums& e = run->measures.excursions;
      sums.push_back(e.sum[j]);
      counts.push_back(static_cast<double>(e.count[j]));
      slip.n_meas += e.count[j];
    }
    slip.strain = pooled_ratio(sums, counts);
    out.gamma_slip.push_back(slip);
  }

  // Contacts.
  if (summary.n_with_contacts > 0) {
    values.clear();
    std::size_t n_bins = 0;
    double bin_width = 0.0;
    for (const RunResult* run : runs) {
      const ContactStatistics& c = run->measures.contacts;
      if (!run->measures.has_contacts || c.n_states == 0) continue;
      values.push_back(c.sum / static_cast<double>(c.n_states));
      n_bins = std::max(n_bins, c.bin_count.size());
      bin_width = c.bin_width;
    }
    out.contacts.push_back(ContactsRow{key, mean_over_runs(values)});
    for (std::size_t b = 0; b < n_bins; ++b) {
      values.clear();
      for (const RunResult* run : runs) {
        const ContactStatistics& c = run->measures.contacts;
        if (!run->measures.has_contacts || b >= c.bin_count.size() || c.bin_count[b] == 0) {
          continue;
        }
        values.push_back(c.bin_sum[b] / static_cast<double>(c.bin_count[b]));
      }
      if (values.empty()) continue;
      out.contacts_profile.push_back(ContactsProfileRow{
          key, (static_cast<double>(b) + 0.5) * bin_width, mean_over_runs(values)});
    }
  }

  // Slips.
  SlipRow slip_row;
  slip_row.key = key;
  values.clear();
  for (const RunResult* run : runs) {
    const SlipStatistics& s = run->measures.slips;
    if (s.strain_span > 0.0) values.push_back(static_cast<double>(s.n_slips) / s.strain_span);
    slip_row.n_slips += s.n_slips;
  }
  slip_row.n_runs = static_cast<std::int64_t>(values.size());
  slip_row.rate = mean_over_runs(values);
  const auto pooled = [&](auto sum_of, auto count_of) {
    sums.clear();
    counts.clear();
    for (const RunResult* run : runs) {
      sums.push_back(sum_of(run->measures.slips));
      counts.push_back(static_cast<double>(count_of(run->measures.slips)));
    }
    return pooled_ratio(sums, counts);
  };
  slip_row.stress_drop = pooled([](const SlipStatistics& s) { return s.sum_stress_drop; },
                                [](const SlipStatistics& s) { return s.n_slips; });
  slip_row.energy_drop = pooled([](const SlipStatistics& s) { return s.sum_energy_drop; },
                                [](const SlipStatistics& s) { return s.n_energy; });
  slip_row.contacts_changed = pooled([](const SlipStatistics& s) { return s.sum_contacts_changed; },
                                     [](const SlipStatistics& s) { return s.n_contacts; });
  out.slips.push_back(slip_row);

  const std::size_t n_bins = histogram.bins();
  for (std::size_t b = 0; b < n_bins; ++b) {
    SlipSizeRow row;
    row.key = key;
    row.low = histogram.edge(b);
    row.high = histogram.edge(b + 1);
    sums.clear();
    counts.clear();
    for (const RunResult* run : runs) {
      const SlipStatistics& s = run->measures.slips;
      const std::int64_t c = b < s.histogram.size() ? s.histogram[b] : 0;
      row.count += c;
      sums.push_back(static_cast<double>(c));
      counts.push_back(static_cast<double>(s.n_slips));
    }
    Estimate share = pooled_ratio(sums, counts);
    const double width = row.high - row.low;
    share.mean /= width;
    share.se /= width;
    row.density = share;
    out.slip_sizes.push_back(row);
  }
  out.ensembles.push_back(summary);
}

}  // namespace

EnsembleTables aggregate(std::span<const RunResult> runs, const MuGrid& grid,
                         const SlipHistogramSpec& histogram) {
  std::map<EnsembleKey, std::vector<const RunResult*>> groups;
  for (const RunResult& run : runs) groups[run.info.key].push_back(&run);
  EnsembleTables tables;
  for (const auto& [key, members] : groups) {
    aggregate_group(key, members, grid, histogram, tables);
  }
  return tables;
}

}  // namespace pipeline
