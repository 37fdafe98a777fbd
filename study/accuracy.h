// The accuracy study's comparison: every run of a variant against the reference run of the same
// packing (same d, N, p~ and seed; the variants share the prepared state, see prepare.* in
// docs/scenes.md), and what each run cost.
//
// Per pair of runs (definitions in docs/accuracy.md):
//   - cost: CPU and wall seconds and force evaluations per unit strain, over the strain steps
//     (the preparation, step 0, is not counted: it is the same for every variant);
//   - both runs sampled at the strains both hold (the coarser step's multiples): max and rms
//     |mu - mu_ref| before the reference's first plastic event (see kJumpFactor), and over the
//     whole run;
//   - slips both could see on that common grid (drops larger than both runs' slip thresholds),
//     matched in order while the runs follow the same path: located (same step), mislocated
//     (within kMatchWindowSteps steps), missed, or spurious (only in the variant); the path is
//     left at the first common strain where |mu - mu_ref| exceeds half the median reference
//     plastic event;
//   - slip counts over the whole run on the common grid, each run at its own threshold (what
//     each would report at the same resolution in strain).
//
// Not here: F(mu) and mu_c shifts (from the per-variant tables and fits, reports/accuracy.h).
#pragma once

#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "study/study_spec.h"
#include "study/workspace.h"

namespace study {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// A slip is matched when it is within this many steps (of the coarser run) of the reference's.
inline constexpr int kMatchWindowSteps = 10;
// A reference slip is a plastic event (for "before the first slip" and the divergence scale)
// when its drop is this many times the change of mu over the steps before and after: along a
// smoothly decreasing branch every step is a drop of about the same size, and none is an event.
inline constexpr double kJumpFactor = 3.0;

// What the comparison needs of one run file.
struct RunTrace {
  int dimension = 0;
  int N = 0;
  double p_tilde = 0.0;
  std::uint64_t seed = 0;
  double d_gamma = 0.0;
  double force_tol = 0.0;       // relax.force_tol
  double slip_threshold = 0.0;  // the analysis' auto threshold for this run
  bool complete = false;
  std::vector<double> gamma, mu;
  std::vector<double> cpu_seconds, wall_seconds, force_evaluations;  // empty if not recorded
};

// Throws std::runtime_error naming the file and the missing series.
RunTrace read_run_trace(const std::filesystem::path& run_file);

struct RunComparison {
  std::string variant;
  int dimension = 0;
  int N = 0;
  double p_tilde = 0.0;
  std::uint64_t seed = 0;
  double d_gamma = 0.0;
  double strain = 0.0;  // the strain both runs cover
  // Cost per unit strain (NaN when not recorded), variant and reference.
  double cpu_per_strain = kNaN, wall_per_strain = kNaN, evals_per_strain = kNaN;
  double ref_cpu_per_strain = kNaN, ref_wall_per_strain = kNaN, ref_evals_per_strain = kNaN;
  // mu before the reference's first slip (seen by both) and over all common strains.
  double gamma_first_slip = kNaN;
  long long points_before = 0;
  double max_dmu_before = kNaN, rms_dmu_before = kNaN;
  double max_dmu_all = kNaN;
  // Slip matching along the common path.
  double gamma_diverged = kNaN;  // NaN: the runs never left the same path
  long long slips_tracked = 0, located = 0, mislocated = 0, missed = 0, spurious = 0;
  // Whole-run slip counts on the common grid, each run at its own threshold.
  long long slips = 0, ref_slips = 0;
};

RunComparison compare_runs(const RunTrace& reference, const RunTrace& variant);

// Compares every non-reference run of the workspace with its reference run and writes
// out/runs.csv (one row per compared run). Returns the comparisons. Throws StudyError when the
// study has no variants or a reference run is missing.
std::vector<RunComparison> compare_workspace(const StudySpec& spec,
                                             const std::filesystem::path& workspace,
                                             const std::filesystem::path& out);

// The CSV columns of runs.csv, in order.
std::vector<std::string> comparison_columns();

}  // namespace study
