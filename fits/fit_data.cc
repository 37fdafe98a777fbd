#include "fits/fit_data.h"

#include <algorithm>
#include <cmath>
#include <set>

namespace fits {
namespace {

constexpr double kStrainFallbackRelativeSe = 1e-3;

}  // namespace

std::vector<std::int64_t> PreparedGroup::usable_sizes(int observable) const {
  std::set<std::int64_t> s;
  for (const PreparedRow& row : rows[static_cast<std::size_t>(observable)]) {
    if (row.usable) s.insert(row.N);
  }
  return {s.begin(), s.end()};
}

int floor_errors(int observable, std::span<const PreparedRow> rows, std::span<const double> values,
                 std::span<double> se) {
  const bool is_f = observable == index_of(Observable::kF);
  int floored = 0;
  std::size_t begin = 0;
  while (begin < rows.size()) {
    std::size_t end = begin;
    while (end < rows.size() && rows[end].N == rows[begin].N) ++end;
    // Smallest positive error of this size (absolute for F, relative for strains).
    double smallest = INFINITY;
    std::int64_t most_states = 0;
    for (std::size_t i = begin; i < end; ++i) {
      if (!rows[i].usable || !std::isfinite(values[i]) || !std::isfinite(se[i])) continue;
      most_states = std::max(most_states, rows[i].n_meas);
      if (se[i] > 0.0) {
        const double e = is_f ? se[i] : se[i] / values[i];
        smallest = std::min(smallest, e);
      }
    }
    for (std::size_t i = begin; i < end; ++i) {
      if (!rows[i].usable || !std::isfinite(values[i]) || !(se[i] <= 0.0)) continue;
      double floor = smallest;
      if (!std::isfinite(floor)) {
        floor = is_f ? 1.0 / static_cast<double>(std::max<std::int64_t>(most_states, 1))
                     : kStrainFallbackRelativeSe;
      }
      se[i] = is_f ? floor : floor * values[i];
      ++floored;
    }
    begin = end;
  }
  return floored;
}

PreparedGroup prepare_group(const Group& group, const DataOptions& options) {
  PreparedGroup out;
  out.key = group.key;
  out.present = group.present;
  std::set<std::int64_t> sizes;
  for (const Observable o : kAllObservables) {
    const std::size_t i = static_cast<std::size_t>(index_of(o));
    RowCounts& counts = out.counts[i];
    for (const TableRow& t : group.rows[i]) {
      PreparedRow row;
      row.N = t.N;
      row.L = t.L;
      row.mu = t.mu;
      row.value = t.value;
      row.se = t.se;
      row.table_se = t.se;
      row.n_meas = t.n_meas;
      row.n_runs = t.n_runs;
      ++counts.total;
      if (!std::isfinite(t.value)) {
        ++counts.not_finite;
      } else if (!std::isfinite(t.se) || t.se < 0.0 || t.n_runs < options.min_runs ||
                 t.n_runs < 2) {
        ++counts.no_error;
      } else if (o == Observable::kF ? (t.value < 0.0 || t.value > 1.0) : !(t.value > 0.0)) {
        ++counts.out_of_range;
      } else if (o == Observable::kGammaMs &&
                 static_cast<double>(t.n_censored) >
                     options.max_censored_fraction * static_cast<double>(t.n_censored + t.n_runs)) {
        ++counts.censored;
      } else {
        row.usable = true;
        ++counts.usable;
        sizes.insert(t.N);
      }
      out.rows[i].push_back(row);
    }
    std::vector<double> values(out.rows[i].size());
    std::vector<double> se(out.rows[i].size());
    for (std::size_t r = 0; r < values.size(); ++r) {
      values[r] = out.rows[i][r].value;
      se[r] = out.rows[i][r].se;
    }
    floor_errors(index_of(o), out.rows[i], values, se);
    for (std::size_t r = 0; r < values.size(); ++r) {
      if (se[r] != out.rows[i][r].se) {
        out.rows[i][r].floored = true;
        out.rows[i][r].se = se[r];
        ++counts.floored;
      }
    }
  }
  out.sizes.assign(sizes.begin(), sizes.end());
  return out;
}

}  // namespace fits
