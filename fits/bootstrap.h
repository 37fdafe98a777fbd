// Bootstrap errors for a group's fits.
//
// Run bootstrap (the main error, when the per-run layer is there): a replicate draws, within
// each ensemble (d, N, p~), as many runs as it has, with replacement, and rebuilds the table
// rows from their sums (run_layer.h); every fit of the group is then refitted from its central
// solution (warm start) on its fixed set of points. One replicate serves all fits of the group,
// so differences between fits (N_min, window, corrections) are not blurred by independent
// resampling noise, and F, gamma_slip and gamma_ms keep their correlations (the same runs).
// Parametric bootstrap (CSV tables only): value + se * N(0, 1), independently per row. It
// ignores the correlation between rows of one run and is the weaker error.
// The usability rules and the standard-error floor of fit_data.h are applied to every replicate;
// a row unusable in a replicate gets weight 0 there.
//
// The reported bootstrap error is half the 15.87-84.13 percentile range of the replicate
// estimates (a 68% interval that one failed or wild replicate cannot inflate); the replicates'
// standard deviation is reported beside it. Replicates whose fit does not converge are dropped
// and counted; with fewer than max(10, half of them) left the error falls back to the
// covariance, with a note.
//
// Not here: the choice of fits (fit_study.h).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "fits/collapse_fit.h"
#include "fits/fit_data.h"
#include "fits/run_layer.h"

namespace fits {

enum class BootstrapMethod { kNone, kRuns, kParametric };
const char* bootstrap_method_name(BootstrapMethod m);  // "none", "run_bootstrap", ...

// The per-run layer's ensembles of one group, linked to its rows.
struct GroupRuns {
  std::vector<const EnsembleRuns*> ensembles;
  std::vector<std::vector<double>> fractions;  // run_fractions of each ensemble
};

// Links every row of `group` to its ensemble and grid point in `layer` and checks that the
// layer, aggregated over all runs, reproduces the rows (value and se to a relative 1e-9).
// Returns the reason if it does not (then the run bootstrap must not be used); on success
// fills `runs` and the rows' ensemble and grid fields.
std::optional<std::string> link_run_layer(PreparedGroup& group, const RunLayer& layer,
                                          const DataOptions& options, GroupRuns& runs);

// Row values and errors of one replicate, laid out as PreparedGroup::rows.
struct Replicate {
  std::array<std::vector<double>, kNumObservables> value;
  std::array<std::vector<double>, kNumObservables> se;  // floored; NaN where unusable
};

class ReplicateSource {
 public:
  // `runs` is required for kRuns. `needed` marks, per observable and row, the rows any fit
  // uses (only those are rebuilt).
  ReplicateSource(const PreparedGroup& group, BootstrapMethod method, const GroupRuns* runs,
                  const DataOptions& options, std::uint64_t seed,
                  const std::array<std::vector<bool>, kNumObservables>& needed);
  BootstrapMethod method() const { return method_; }
  // Replicate b (deterministic in seed and b).
  void draw(int b, Replicate& out) const;

 private:
  const PreparedGroup& group_;
  BootstrapMethod method_;
  const GroupRuns* runs_;
  DataOptions options_;
  std::uint64_t seed_;
  std::vector<std::pair<std::size_t, std::size_t>> grid_ranges_;  // per ensemble
};

// A fit to bootstrap: its problem (the central solution is result->state).
struct BootstrapTarget {
  CollapseProblem* problem = nullptr;
  FitResult* result = nullptr;
};

// Marks the rows the targets' problems use.
std::array<std::vector<bool>, kNumObservables> needed_rows(
    const PreparedGroup& group, const std::vector<BootstrapTarget>& targets);

// Runs `resamples` replicates over all targets and writes the bootstrap errors into their
// results (error, error_bootstrap, bootstrap_mean, bootstrap_std, error_method, counts).
// The problems get their central point values back (their state is the last replicate's).
void run_bootstrap(const ReplicateSource& source, std::vector<BootstrapTarget>& targets,
                   int resamples, const FitSettings& settings);

}  // namespace fits
