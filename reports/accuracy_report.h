// The accuracy report: what each relaxation setting of an accuracy study (data/studies/
// accuracy.toml) costs and how far its results are from the reference run of the same packings.
//
// Inputs, all in the study workspace: accuracy/runs.csv and accuracy/variants.csv (the run by
// run comparison, study/accuracy.h), tables/<variant>/F.csv and fit/<variant>/fit.json (each
// variant analysed and fitted on its own). Output: report.md with the table of every setting per
// (d, p~), the shift of F(mu) and of the fitted mu_c, the single-setting effects against the
// baseline, the recommended setting per pressure and a Pareto plot (error against time), plus
// the tables as CSV and LaTeX and accuracy_summary.csv (one row per variant and (d, p~)).
//
// A setting is acceptable when, against the reference (criteria and reasons in docs/accuracy.md):
//   - the median over runs of max |mu - mu_ref| before the first slip is <= kMaxMuError,
//   - |shift of mu at F = 1/2| (mean over N) is <= kMaxFShift,
//   - at most kMaxSlipMissFraction of the slips followed are missed or mislocated;
// the recommended setting is the acceptable one with the least CPU time per unit strain.
#pragma once

#include <filesystem>

#include "reports/report.h"

namespace reports {

inline constexpr double kMaxMuError = 1e-4;
inline constexpr double kMaxFShift = 1e-3;
inline constexpr double kMaxSlipMissFraction = 0.1;

// Throws ReportError when accuracy/runs.csv is missing or malformed.
ReportResult build_accuracy_report(const std::filesystem::path& workspace,
                                   const std::filesystem::path& out, bool figures = true);

}  // namespace reports
