// CollapseFit: one scaling-collapse fit (a set of observables, N_min, |x| window, corrections)
// as a Ceres problem, solved from a multistart around the automatic start, with a status that
// says honestly how it ended (in the spirit of ceres::Solver::Summary).
//
// Joint fits: F and <gamma_slip> share mu_c and nu; <gamma_ms> shares mu_c and has its own
// nu_ms and beta_ms/nu_ms; omega is shared; every observable has its own shape and correction
// coefficients. Any non-empty subset of the observables can be fitted.
//
// Procedure (fit_collapse):
//   1. refuse (status failed) unless every fitted observable has usable rows at two sizes with
//      N >= N_min (three with fitted corrections);
//   2. points: the |x| window at the start (fit_points.h);
//   3. multistart: the start itself and n_starts - 1 quasi-random (Halton) points around it,
//      mu_c within +-1 transition width, nu and nu_ms within a factor 1.5, omega in [0.3, 3];
//      the shapes of each start come from the linear fits at its (mu_c, nu); every start is
//      solved by Levenberg-Marquardt and the lowest cost wins;
//   4. the window is recomputed at the winner and the fit repeated until the set of points no
//      longer changes (at most window_iterations times), then the multistart is repeated on the
//      final window so that the reported agreement refers to the reported fit;
//   5. Ceres covariance at the solution, scaled by chi2/dof.
// 6. check_alternatives, after the bootstrap (below).
// Status (first that applies):
//   failed     the solver did not converge, too few sizes or degrees of freedom, a degenerate
//              collapse (no two sizes overlap in x; F does not cross from high to low inside
//              the window; a singular Jacobian), or a non-finite result;
//   at_bound   a physical parameter ends on its bound (the number is the bound, not a fit);
//   poor       chi2/dof above max_chi2_per_dof, a fitted f that is not monotone in the window,
//              rows from a median of fewer than 10 runs (unreliable errors), or a second
//              minimum the data do not tell apart (check_alternatives);
//   converged  otherwise.
// A start "agrees" with the best when it reaches the same cost (relative 1e-6) and the same
// physical parameters (mu_c within 1e-3 w, the others within 1e-3 relative, omega 1e-2).
//
// Not here: bootstrap errors (bootstrap.h) and the N_min sweep (fit_study.h).
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "fits/auto_start.h"
#include "fits/fit_points.h"

namespace ceres {
class Problem;
}

namespace fits {

enum class Corrections { kNone, kFitted, kFixedOmega };
const char* corrections_name(Corrections c);  // "none", "fitted", "fixed_omega"

struct FitSettings {
  int f_terms = 4;       // F: erfc of a cubic
  int strain_terms = 4;  // log G: a cubic
  Bounds bounds;
  double omega_fixed = 1.0;  // with Corrections::kFixedOmega
  int n_starts = 12;
  double max_chi2_per_dof = 3.0;
  int max_iterations = 200;
  int window_iterations = 4;
};

struct FitSpec {
  std::array<bool, kNumObservables> observables{};
  std::int64_t n_min = 0;
  double x_window = 3.0;
  Corrections corrections = Corrections::kNone;

  // "F+gamma_slip/none/N_min=64/x=3"
  std::string id() const;
  std::string observables_label() const;  // "F+gamma_slip"
  WindowSpec window() const { return {observables, n_min, x_window}; }
  bool has(Observable o) const { return observables[static_cast<std::size_t>(index_of(o))]; }
};

enum class FitStatus { kConverged, kAtBound, kPoor, kFailed };
const char* status_name(FitStatus s);

struct ParameterEstimate {
  bool fitted = false;  // free in this fit
  bool fixed = false;   // held at a given value (omega with fixed corrections)
  bool at_bound = false;
  double value = std::numeric_limits<double>::quiet_NaN();
  // The error reported: the bootstrap's if it ran, else the covariance's.
  double error = std::numeric_limits<double>::quiet_NaN();
  double error_covariance = std::numeric_limits<double>::quiet_NaN();
  double error_bootstrap = std::numeric_limits<double>::quiet_NaN();  // 68% percentile half-width
  double bootstrap_mean = std::numeric_limits<double>::quiet_NaN();
  double bootstrap_std = std::numeric_limits<double>::quiet_NaN();
  // Replicate b's estimate for b = 0 .. resamples - 1 (NaN where that replicate's fit did not
  // converge), when the bootstrap errors were used. Two fits whose replicates drew the same runs
  // (same seed, same ensembles and runs in the same order) can be differenced replicate by
  // replicate: the error of a difference of correlated estimates.
  std::vector<double> bootstrap_values;
};

struct FitResult {
  FitSpec spec;
  FitStatus status = FitStatus::kFailed;
  std::string reason = "not run";
  std::vector<std::string> notes;
  std::array<ParameterEstimate, kNumParameters> parameters{};

  double chi2 = std::numeric_limits<double>::quiet_NaN();
  int dof = 0;
  double chi2_per_dof = std::numeric_limits<double>::quiet_NaN();
  std::array<int, kNumObservables> n_points{};
  int n_free = 0;
  std::vector<std::int64_t> sizes;  // sizes with points in the window
  double L_min = 0.0;

  int starts = 0;
  int starts_converged = 0;
  int starts_agreed = 0;
  int iterations = 0;  // of the final solve
  int window_iterations = 0;
  std::string termination;  // Ceres's message of the final solve

  std::string error_method = "covariance";  // or "run_bootstrap", "parametric_bootstrap"
  int bootstrap_requested = 0;
  int bootstrap_succeeded = 0;

  ParameterState state;  // the solution, internal units
  bool has_solution = false;

  // Other minima the multistart converged to (distinct from the best, lowest chi2 first, at
  // most kMaxAlternatives), for check_alternatives.
  struct Alternative {
    double chi2 = 0.0;
    std::array<double, kNumParameters> values{};
  };
  std::vector<Alternative> alternatives;
  static constexpr std::size_t kMaxAlternatives = 5;

  const ParameterEstimate& operator[](Parameter p) const {
    return parameters[static_cast<std::size_t>(index_of(p))];
  }
  ParameterEstimate& operator[](Parameter p) {
    return parameters[static_cast<std::size_t>(index_of(p))];
  }
};

// Which physical parameters a spec frees (omega only with fitted corrections).
std::array<bool, kNumParameters> free_parameters(const FitSpec& spec);

// A Ceres problem over fixed points; reusable (the bootstrap changes point values and solves
// again). Not copyable or movable: Ceres holds pointers into it.
class CollapseProblem {
 public:
  CollapseProblem(const ScaledAxes& axes, const FitSpec& spec, const FitSettings& settings,
                  std::vector<FitPoint> points);
  ~CollapseProblem();
  CollapseProblem(const CollapseProblem&) = delete;
  CollapseProblem& operator=(const CollapseProblem&) = delete;

  struct Outcome {
    bool converged = false;                                 // Ceres CONVERGENCE
    bool usable = false;                                    // finite cost and parameters
    bool abandoned = false;                                 // stopped early, see solve()
    double cost = std::numeric_limits<double>::infinity();  // chi2 / 2
    int iterations = 0;
    std::string message;
  };

  // Solves from `start` (clamped into the bounds); the solution is state(). A solve whose cost
  // is still above `abandon_above` after kAbandonAfter iterations is stopped (abandoned, not
  // converged): a multistart start heading for a worse minimum.
  // `tolerance` is Ceres's function, gradient and parameter tolerance.
  Outcome solve(const ParameterState& start, int max_iterations,
                double abandon_above = std::numeric_limits<double>::infinity(),
                double tolerance = kTolerance);
  static constexpr double kTolerance = 1e-10;
  static constexpr int kAbandonAfter = 15;
  const ParameterState& state() const { return state_; }
  const std::vector<FitPoint>& points() const { return points_; }
  // Point values and weights, for bootstrap replicates (the set of points, and their storage,
  // which the cost functions point into, are fixed).
  std::span<FitPoint> mutable_points() { return points_; }
  int n_free() const { return n_free_; }
  const FitSpec& spec() const { return spec_; }
  const ScaledAxes& axes() const { return axes_; }
  // Unscaled standard deviations of the free physical parameters (internal units for mu_c),
  // from the Jacobian at state(); false (with `why`) if it is singular.
  bool covariance(std::array<double, kNumParameters>& sigma, std::string& why);

 private:
  void build();
  void clamp(ParameterState& s) const;

  ScaledAxes axes_;
  FitSpec spec_;
  FitSettings settings_;
  std::vector<FitPoint> points_;
  ParameterState state_;
  std::unique_ptr<ceres::Problem> problem_;
  int n_free_ = 0;
  double m_min_ = 0.0;
  double m_max_ = 0.0;
};

// One fit with everything above. `warm` (optional) replaces the group start as the centre of
// the multistart, e.g. the fit without corrections for the fit with them. `problem_out`
// receives the final problem for the bootstrap (may be null).
FitResult fit_collapse(const PreparedGroup& group, const GroupStart& start, const FitSpec& spec,
                       const FitSettings& settings, const ParameterState* warm,
                       std::unique_ptr<CollapseProblem>* problem_out);

// Sets the physical values of `result` from its state (no errors).
void fill_values(FitResult& result, const ScaledAxes& axes);

// Demotes a converged fit to poor when another minimum of the multistart is statistically
// competitive and lies outside the error bars: its chi2 exceeds the best by at most 4 (two
// standard deviations) after dividing by kappa, and a critical parameter differs by more than
// its error. kappa is the median over the fitted parameters of (bootstrap error / covariance
// error)^2, at least 1: with run-correlated rows the naive chi2 differences are kappa times too
// large. (The warm-started bootstrap stays in one basin and cannot see a second one.) Call
// after the errors are final.
void check_alternatives(FitResult& result);

}  // namespace fits
