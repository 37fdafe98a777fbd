// FitStudy: every fit of one (d, p~) group, the N_min choice and the systematic error.
//
// For each observable set (the joint fit of every requested observable, and each observable
// alone when `separate`), each corrections setting (none; fitted or fixed omega) and each N_min
// of the sweep, one fit_collapse. Fits with corrections start from the same fit without them.
// Then one bootstrap over all fits (bootstrap.h).
//
// N_min rule (the paper's: "vary N_min until the fits become insensitive to it"): in each
// series (observable set, corrections), N_min is the smallest value whose converged fit agrees
// with every converged fit at a larger N_min, agreement meaning that each critical parameter
// (mu_c, nu, beta/nu, nu_ms, beta_ms/nu_ms; omega is not compared) differs by at most
// agreement_sigma * sqrt(e1^2 + e2^2). The errors of nested fits are correlated, which makes
// this test conservative (it accepts more easily than for independent fits); the spread below
// is reported to make up for it.
// Window sweep: at the chosen N_min of the joint series, the fit is repeated for every |x|
// window of window_sweep (bootstrapped with the same replicates).
// Systematic error of a choice: half the range (max - min) of each parameter over the converged
// fits of its series at N_min >= the chosen one and its window variants.
// (NaN with a single variant.)
// Headline, among the joint series: the one without corrections if its N_min choice sits on a
// plateau (a converged fit at larger N_min agrees; the paper's practice: plain scaling forms,
// corrections as a check); else the corrected one if it does; else whichever found a fit (with
// a warning that no plateau was seen); the other one is compared in the reason.
//
// Not here: reading files or writing output (cli.h, fit_output.h).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "fits/auto_start.h"
#include "fits/bootstrap.h"
#include "fits/collapse_fit.h"
#include "fits/fit_data.h"
#include "fits/run_layer.h"
#include "fits/table.h"

namespace fits {

enum class BootstrapChoice { kAuto, kRuns, kParametric, kNone };

struct StudyOptions {
  FitSettings fit;
  DataOptions data;
  std::array<bool, kNumObservables> observables = {true, true, true};
  bool separate = true;
  std::vector<std::int64_t> n_min;  // empty: every size that leaves min_sizes sizes
  int min_sizes = 3;
  double x_window = 3.0;
  std::vector<double> window_sweep = {2.0, 4.0};
  bool without_corrections = true;
  bool with_corrections = true;
  bool fix_omega = false;  // corrections with omega = fit.omega_fixed instead of fitted
  int bootstrap = 200;
  BootstrapChoice bootstrap_choice = BootstrapChoice::kAuto;
  std::uint64_t seed = 1;
  double agreement_sigma = 1.0;
};

struct Selection {
  std::string observables;  // FitSpec::observables_label
  Corrections corrections = Corrections::kNone;
  bool found = false;
  std::int64_t n_min = 0;
  std::string why;
  int fit = -1;               // index into GroupResult::fits
  bool plateau = false;       // some converged fit at a larger N_min agrees with it
  std::vector<int> variants;  // fits the systematic spread is taken over
  std::array<double, kNumParameters> systematic{};  // NaN where not fitted
};

struct GroupResult {
  GroupKey key;
  std::vector<std::int64_t> sizes;
  std::array<bool, kNumObservables> present{};
  std::array<RowCounts, kNumObservables> counts{};
  bool refused = false;
  std::string refusal;
  GroupStart start;
  BootstrapMethod bootstrap_method = BootstrapMethod::kNone;
  std::string bootstrap_note;  // why the run bootstrap was not used, if it was not
  // With the run bootstrap: the ensembles in the order replicates draw from them, each with the
  // seeds of its runs in layer order (empty if the layer does not record them). Replicate b of
  // two fits drew the same packings if these, the seed and the number of resamples agree.
  struct BootstrapEnsemble {
    std::int64_t N = 0;
    std::vector<std::int64_t> seeds;
  };
  std::vector<BootstrapEnsemble> bootstrap_runs;
  std::vector<std::int64_t> n_min_values;
  std::vector<FitResult> fits;
  std::vector<Selection> selections;
  int headline = -1;  // index into selections
  std::string headline_why;
};

GroupResult fit_group(const Group& group, const RunLayer* layer, const StudyOptions& options);

// The N_min values of the automatic sweep for these sizes.
std::vector<std::int64_t> automatic_n_min(const std::vector<std::int64_t>& sizes, int min_sizes);

// The N_min rule over `series` (indices into fits, ascending N_min). Exposed for tests.
Selection choose_n_min(const std::vector<FitResult>& fits, const std::vector<int>& series,
                       double agreement_sigma);

}  // namespace fits
