#include "fits/bootstrap.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>

#include "common/percentile.h"
#include "fits/random.h"

namespace fits {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kLinkTolerance = 1e-9;  // relative, table vs re-aggregated layer
constexpr int kMinReplicates = 10;
// Replicates start at the central solution and converge in a few iterations; one that needs
// more has wandered off and is counted as not converged.
constexpr int kReplicateIterations = 50;
// A relative cost change of 1e-8 leaves the parameters within about 1e-2 of their statistical
// error from the replicate's optimum (LM converges quadratically there).
constexpr double kReplicateTolerance = 1e-8;

// Failed and at_bound fits report no error, so they are not resampled.
bool worth_bootstrapping(const FitResult& r) {
  return r.has_solution && (r.status == FitStatus::kConverged || r.status == FitStatus::kPoor);
}

bool same_number(double a, double b) {
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  return std::fabs(a - b) <= kLinkTolerance * std::max({std::fabs(a), std::fabs(b), 1e-300});
}

std::string format(double x) {
  std::ostringstream s;
  s.precision(12);
  s << x;
  return s.str();
}

// Usability of a replicate row (fit_data.h rules).
bool usable_row(int observable, double value, double se, std::int64_t n_runs,
                std::int64_t n_censored, const DataOptions& options) {
  if (!std::isfinite(value) || !std::isfinite(se) || se < 0.0) return false;
  if (n_runs < std::max<std::int64_t>(options.min_runs, 2)) return false;
  if (observable == index_of(Observable::kF)) return value >= 0.0 && value <= 1.0;
  if (!(value > 0.0)) return false;
  if (observable == index_of(Observable::kGammaMs) &&
      static_cast<double>(n_censored) >
          options.max_censored_fraction * static_cast<double>(n_censored + n_runs)) {
    return false;
  }
  return true;
}

}  // namespace

const char* bootstrap_method_name(BootstrapMethod m) {
  switch (m) {
    case BootstrapMethod::kNone:
      return "none";
    case BootstrapMethod::kRuns:
      return "run_bootstrap";
    case BootstrapMethod::kParametric:
      return "parametric_bootstrap";
  }
  return "?";
}

std::optional<std::string> link_run_layer(PreparedGroup& group, const RunLayer& layer,
                                          const DataOptions& options, GroupRuns& runs) {
  (void)options;
  std::map<std::int64_t, int> by_size;
  GroupRuns linked;
  for (const EnsembleRuns& e : layer.ensembles) {
    if (e.d != group.key.d || e.p_tilde != group.key.p_tilde) continue;
    if (by_size.count(e.N)) return "per_run.h5 has ensemble N=" + std::to_string(e.N) + " twice";
    by_size[e.N] = static_cast<int>(linked.ensembles.size());
    linked.ensembles.push_back(&e);
    linked.fractions.push_back(run_fractions(e));
  }
  if (linked.ensembles.empty()) return std::string("per_run.h5 has no runs of this (d, p_tilde)");
  std::vector<EnsembleEstimates> all(linked.ensembles.size());
  for (std::size_t e = 0; e < linked.ensembles.size(); ++e) {
    const EnsembleRuns& runs_e = *linked.ensembles[e];
    std::vector<std::uint32_t> picks(runs_e.n_runs);
    for (std::size_t r = 0; r < picks.size(); ++r) picks[r] = static_cast<std::uint32_t>(r);
    aggregate_runs(runs_e, linked.fractions[e], picks, 0, runs_e.grid_size(), all[e]);
  }
  std::array<std::vector<std::pair<int, int>>, kNumObservables> links;
  for (int o = 0; o < kNumObservables; ++o) {
    for (const PreparedRow& row : group.rows[static_cast<std::size_t>(o)]) {
      const std::string where = std::string(observable_name(static_cast<Observable>(o))) +
                                " row N=" + std::to_string(row.N) + " mu=" + format(row.mu);
      const auto it = by_size.find(row.N);
      if (it == by_size.end()) return where + " has no ensemble in per_run.h5";
      const EnsembleRuns& e = *linked.ensembles[static_cast<std::size_t>(it->second)];
      const auto g = std::lower_bound(e.mu.begin(), e.mu.end(),
                                      row.mu - 1e-12 * std::max(1.0, std::fabs(row.mu)));
      if (g == e.mu.end() || std::fabs(*g - row.mu) > 1e-12 * std::max(1.0, std::fabs(row.mu))) {
        return where + " is not on the per_run.h5 grid";
      }
      const int j = static_cast<int>(g - e.mu.begin());
      const EnsembleEstimates& est = all[static_cast<std::size_t>(it->second)];
      const std::size_t ju = static_cast<std::size_t>(j);
      double value = est.f[ju];
      double se = est.f_se[ju];
      if (o == index_of(Observable::kGammaSlip)) {
        value = est.slip[ju];
        se = est.slip_se[ju];
      } else if (o == index_of(Observable::kGammaMs)) {
        value = est.ms[ju];
        se = est.ms_se[ju];
      }
      if (!same_number(value, row.value) || !same_number(se, row.table_se)) {
        return where + ": per_run.h5 gives " + format(value) + " +- " + format(se) +
               ", the table " + format(row.value) + " +- " + format(row.table_se);
      }
      links[static_cast<std::size_t>(o)].emplace_back(it->second, j);
    }
  }
  for (int o = 0; o < kNumObservables; ++o) {
    auto& rows = group.rows[static_cast<std::size_t>(o)];
    for (std::size_t r = 0; r < rows.size(); ++r) {
      rows[r].ensemble = links[static_cast<std::size_t>(o)][r].first;
      rows[r].grid = links[static_cast<std::size_t>(o)][r].second;
    }
  }
  runs = std::move(linked);
  return std::nullopt;
}

ReplicateSource::ReplicateSource(const PreparedGroup& group, BootstrapMethod method,
                                 const GroupRuns* runs, const DataOptions& options,
                                 std::uint64_t seed,
                                 const std::array<std::vector<bool>, kNumObservables>& needed)
    : group_(group), method_(method), runs_(runs), options_(options), seed_(seed) {
  if (method_ == BootstrapMethod::kRuns && runs_ != nullptr) {
    grid_ranges_.assign(runs_->ensembles.size(), {std::numeric_limits<std::size_t>::max(), 0});
    for (int o = 0; o < kNumObservables; ++o) {
      const auto& rows = group_.rows[static_cast<std::size_t>(o)];
      for (std::size_t r = 0; r < rows.size(); ++r) {
        if (!needed[static_cast<std::size_t>(o)][r] || rows[r].ensemble < 0) continue;
        auto& range = grid_ranges_[static_cast<std::size_t>(rows[r].ensemble)];
        range.first = std::min(range.first, static_cast<std::size_t>(rows[r].grid));
        range.second = std::max(range.second, static_cast<std::size_t>(rows[r].grid) + 1);
      }
    }
  }
}

void ReplicateSource::draw(int b, Replicate& out) const {
  Rng rng(seed_, static_cast<std::uint64_t>(b) + 1);
  for (int o = 0; o < kNumObservables; ++o) {
    const std::size_t n = group_.rows[static_cast<std::size_t>(o)].size();
    out.value[static_cast<std::size_t>(o)].assign(n, kNaN);
    out.se[static_cast<std::size_t>(o)].assign(n, kNaN);
  }
  if (method_ == BootstrapMethod::kParametric) {
    for (int o = 0; o < kNumObservables; ++o) {
      const auto& rows = group_.rows[static_cast<std::size_t>(o)];
      for (std::size_t r = 0; r < rows.size(); ++r) {
        if (!rows[r].usable) continue;
        out.value[static_cast<std::size_t>(o)][r] = rows[r].value + rows[r].se * rng.normal();
        out.se[static_cast<std::size_t>(o)][r] = rows[r].se;
      }
    }
    return;
  }
  if (method_ != BootstrapMethod::kRuns || runs_ == nullptr) {
    for (int o = 0; o < kNumObservables; ++o) {
      const auto& rows = group_.rows[static_cast<std::size_t>(o)];
      for (std::size_t r = 0; r < rows.size(); ++r) {
        if (!rows[r].usable) continue;
        out.value[static_cast<std::size_t>(o)][r] = rows[r].value;
        out.se[static_cast<std::size_t>(o)][r] = rows[r].se;
      }
    }
    return;
  }
  std::vector<EnsembleEstimates> estimates(runs_->ensembles.size());
  std::vector<std::uint32_t> picks;
  for (std::size_t e = 0; e < runs_->ensembles.size(); ++e) {
    const EnsembleRuns& runs_e = *runs_->ensembles[e];
    picks.resize(runs_e.n_runs);
    for (auto& p : picks) p = static_cast<std::uint32_t>(rng.below(runs_e.n_runs));
    const auto [begin, end] = grid_ranges_[e];
    if (begin < end) aggregate_runs(runs_e, runs_->fractions[e], picks, begin, end, estimates[e]);
  }
  for (int o = 0; o < kNumObservables; ++o) {
    const auto& rows = group_.rows[static_cast<std::size_t>(o)];
    auto& values = out.value[static_cast<std::size_t>(o)];
    auto& se = out.se[static_cast<std::size_t>(o)];
    for (std::size_t r = 0; r < rows.size(); ++r) {
      const PreparedRow& row = rows[r];
      if (!row.usable || row.ensemble < 0) continue;
      const auto [begin, end] = grid_ranges_[static_cast<std::size_t>(row.ensemble)];
      const std::size_t j = static_cast<std::size_t>(row.grid);
      if (j < begin || j >= end) continue;
      const EnsembleEstimates& est = estimates[static_cast<std::size_t>(row.ensemble)];
      double v = est.f[j];
      double s = est.f_se[j];
      std::int64_t n_runs = est.f_runs[j];
      std::int64_t censored = 0;
      if (o == index_of(Observable::kGammaSlip)) {
        v = est.slip[j];
        s = est.slip_se[j];
        n_runs = est.slip_runs[j];
      } else if (o == index_of(Observable::kGammaMs)) {
        v = est.ms[j];
        s = est.ms_se[j];
        n_runs = est.ms_runs[j];
        censored = est.ms_censored[j];
      }
      if (!usable_row(o, v, s, n_runs, censored, options_)) continue;
      values[r] = v;
      se[r] = s;
    }
    floor_errors(o, rows, values, se);
  }
}

std::array<std::vector<bool>, kNumObservables> needed_rows(
    const PreparedGroup& group, const std::vector<BootstrapTarget>& targets) {
  std::array<std::vector<bool>, kNumObservables> needed;
  for (int o = 0; o < kNumObservables; ++o) {
    needed[static_cast<std::size_t>(o)].assign(group.rows[static_cast<std::size_t>(o)].size(),
                                               false);
  }
  for (const BootstrapTarget& t : targets) {
    if (t.problem == nullptr) continue;
    for (const FitPoint& p : t.problem->points()) {
      needed[static_cast<std::size_t>(p.observable)][static_cast<std::size_t>(p.row)] = true;
    }
  }
  return needed;
}

void run_bootstrap(const ReplicateSource& source, std::vector<BootstrapTarget>& targets,
                   int resamples, const FitSettings& settings) {
  if (resamples <= 0 || source.method() == BootstrapMethod::kNone) return;
  std::vector<std::vector<std::array<double, kNumParameters>>> samples(targets.size());
  // The same by replicate index, NaN where the replicate's fit did not converge.
  std::array<double, kNumParameters> not_converged;
  not_converged.fill(std::numeric_limits<double>::quiet_NaN());
  std::vector<std::vector<std::array<double, kNumParameters>>> by_replicate(
      targets.size(), std::vector<std::array<double, kNumParameters>>(
                          static_cast<std::size_t>(resamples), not_converged));
  std::vector<std::vector<FitPoint>> central(targets.size());
  for (std::size_t t = 0; t < targets.size(); ++t) {
    if (targets[t].problem) central[t] = targets[t].problem->points();
  }
  Replicate replicate;
  for (int b = 0; b < resamples; ++b) {
    source.draw(b, replicate);
    for (std::size_t t = 0; t < targets.size(); ++t) {
      BootstrapTarget& target = targets[t];
      if (target.problem == nullptr || !worth_bootstrapping(*target.result)) continue;
      for (FitPoint& p : target.problem->mutable_points()) {
        const double v =
            replicate
                .value[static_cast<std::size_t>(p.observable)][static_cast<std::size_t>(p.row)];
        const double s =
            replicate.se[static_cast<std::size_t>(p.observable)][static_cast<std::size_t>(p.row)];
        if (std::isfinite(v) && std::isfinite(s) && s > 0.0) {
          p.value = v;
          p.inv_se = 1.0 / s;
        } else {
          p.value = 0.0;
          p.inv_se = 0.0;
        }
      }
      const CollapseProblem::Outcome outcome = target.problem->solve(
          target.result->state, std::min(settings.max_iterations, kReplicateIterations),
          std::numeric_limits<double>::infinity(), kReplicateTolerance);
      if (!outcome.converged) continue;
      std::array<double, kNumParameters> values{};
      for (const Parameter p : kAllParameters) {
        values[static_cast<std::size_t>(index_of(p))] =
            target.problem->state().physical(p, target.problem->axes());
      }
      samples[t].push_back(values);
      by_replicate[t][static_cast<std::size_t>(b)] = values;
    }
  }
  for (std::size_t t = 0; t < targets.size(); ++t) {
    BootstrapTarget& target = targets[t];
    if (target.problem == nullptr) continue;
    std::copy(central[t].begin(), central[t].end(), target.problem->mutable_points().begin());
    FitResult& r = *target.result;
    if (!worth_bootstrapping(r)) {
      if (r.has_solution) {
        r.notes.push_back(std::string("no bootstrap: a ") + status_name(r.status) +
                          " fit has no error to estimate");
      }
      continue;
    }
    r.bootstrap_requested = resamples;
    r.bootstrap_succeeded = static_cast<int>(samples[t].size());
    if (r.bootstrap_succeeded < std::max(kMinReplicates, resamples / 2)) {
      r.notes.push_back("bootstrap: only " + std::to_string(r.bootstrap_succeeded) + " of " +
                        std::to_string(resamples) +
                        " replicates converged; errors are the covariance's");
      continue;
    }
    if (r.bootstrap_succeeded < resamples) {
      r.notes.push_back("bootstrap: " + std::to_string(resamples - r.bootstrap_succeeded) + " of " +
                        std::to_string(resamples) + " replicates did not converge");
    }
    r.error_method = bootstrap_method_name(source.method());
    for (const Parameter p : kAllParameters) {
      ParameterEstimate& e = r[p];
      if (!e.fitted) continue;
      std::vector<double> v;
      for (const auto& s : samples[t]) v.push_back(s[static_cast<std::size_t>(index_of(p))]);
      std::sort(v.begin(), v.end());
      double mean = 0.0;
      for (const double x : v) mean += x;
      mean /= static_cast<double>(v.size());
      double squares = 0.0;
      for (const double x : v) squares += (x - mean) * (x - mean);
      e.bootstrap_mean = mean;
      e.bootstrap_std =
          std::sqrt(squares / static_cast<double>(std::max<std::size_t>(v.size() - 1, 1)));
      e.error_bootstrap = common::one_sigma_half_range(v);
      if (!e.at_bound) e.error = e.error_bootstrap;
      e.bootstrap_values.clear();
      for (const auto& values : by_replicate[t]) {
        e.bootstrap_values.push_back(values[static_cast<std::size_t>(index_of(p))]);
      }
    }
  }
}

}  // namespace fits
