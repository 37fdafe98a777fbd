// FitOutput: fit.json and fit.md from the groups' results (DESIGN.md section 6).
//
// fit.json (format "yieldscale fit", format_version 1):
//   program {version, git_revision}, inputs {tables_dir, files [{name, rows, fnv1a64}],
//   per_run_layer {name, present, fnv1a64}}, settings {every option, resolved},
//   groups [{d, p_tilde, sizes, refused, refusal, rows {per observable: total, usable, floored,
//            no_error, not_finite, out_of_range, censored}, start {method, notes, mu_c, nu,
//            nu_ms, axes {mu_c0, mu_width, L_ref}, crossings [{N, mu_half, width}]},
//            error_method, error_note, bootstrap_runs [{N, seeds}] (run bootstrap only: the
//            ensembles in drawing order, their runs' seeds in layer order), n_min_values,
//            fits [{id, observables, N_min, corrections, x_window, status, reason, notes, chi2,
//                   dof, chi2_per_dof, n_points {F, gamma_slip, gamma_ms}, n_parameters, sizes,
//                   L_min, starts {total, converged, agreed}, error_method,
//                   bootstrap {requested, succeeded},
//                   parameters {mu_c, nu, beta_over_nu, nu_ms, beta_ms_over_nu_ms, omega: each
//                     null if not in the fit, else {value, error, error_bootstrap,
//                     error_covariance, bootstrap_mean, bootstrap_std, bootstrap_values
//                     [replicate b's estimate, null where it did not converge; empty without
//                     bootstrap errors], at_bound, fixed}},
//                   alternatives [{chi2, parameter: value}] (other minima of the multistart),
//                   diagnostic_values (failed fits only),
//                   scaling_functions {per observable: {form, x, L_ref, w, L_min, nu,
//                                      coefficients, corrections {c_s, c_w[, c_a]}}}}],
//            selections [{observables, corrections, N_min, why, fit, variants,
//                         parameters {name: {value, error, systematic}}}],
//            chosen {the headline selection, plus why} or null, chosen_why}]
// A failed fit has every value and error null (its numbers are under diagnostic_values): it is
// never a result. A parameter at its bound has a null error. NaN is written as null.
//
// fit.md: per group, the chosen result with statistical and systematic errors, and a table of
// every fit (parameters with errors, chi2/dof, status) against N_min.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "fits/fit_study.h"
#include "fits/table.h"

namespace fits {

struct OutputContext {
  std::string program_version;
  std::string git_revision;
  std::filesystem::path tables_dir;
  std::vector<const Table*> tables;  // the tables read
  bool per_run_layer_present = false;
  std::string per_run_layer_hash;
  const StudyOptions* options = nullptr;  // echoed as settings
};

std::string fit_json(const std::vector<GroupResult>& groups, const OutputContext& context);
std::string fit_markdown(const std::vector<GroupResult>& groups, const OutputContext& context);

// "0.06061 ± 0.00012": the error to two significant digits, the value to the same decimal.
std::string format_with_error(double value, double error);

}  // namespace fits
