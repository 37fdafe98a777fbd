#include "fits/collapse_fit.h"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

namespace fits {
namespace {

constexpr double kStartMuSpread = 1.0;  // multistart: mu_c within +-1 width (units of w)
constexpr double kStartNuFactor = 1.5;  // nu, nu_ms within a factor 1.5
constexpr double kStartOmegaMin = 0.3;  // omega in [0.3, 3]
constexpr double kStartOmegaMax = 3.0;
constexpr double kAgreeCost = 1e-6;       // relative cost difference of agreeing starts
constexpr double kAgreeMu = 1e-3;         // mu_c difference, units of w
constexpr double kAgreeRelative = 1e-3;   // nu, nu_ms, beta/nu
constexpr double kAgreeOmega = 1e-2;      // omega (often weakly determined)
constexpr double kBoundTolerance = 1e-7;  // of the bound range: "on the bound"
constexpr double kMinFSpan = 0.5;         // F must fall by this much inside the window
constexpr int kMonotoneSamples = 201;
constexpr double kWindowSlack = 0.01;  // window settled when <= 1% of its points change
// Below a median of 10 runs per fitted row the standard errors (estimated from those runs) are
// themselves uncertain by more than 24%, and the bootstrap over so few runs has few distinct
// resamples: chi2 and the parameter errors cannot be trusted.
constexpr std::int64_t kReliableRuns = 10;

double halton(int index, int base) {
  double f = 1.0;
  double r = 0.0;
  while (index > 0) {
    f /= base;
    r += f * (index % base);
    index /= base;
  }
  return r;
}

std::string format(double x, int precision = 4) {
  std::ostringstream s;
  s.precision(precision);
  s << x;
  return s.str();
}

// Points in one set and not the other (both are sorted by observable, then row).
std::size_t point_difference(const std::vector<FitPoint>& a, const std::vector<FitPoint>& b) {
  std::size_t i = 0;
  std::size_t j = 0;
  std::size_t differ = 0;
  const auto key = [](const FitPoint& p) { return std::pair(p.observable, p.row); };
  while (i < a.size() || j < b.size()) {
    if (j == b.size() || (i < a.size() && key(a[i]) < key(b[j]))) {
      ++differ;
      ++i;
    } else if (i == a.size() || key(b[j]) < key(a[i])) {
      ++differ;
      ++j;
    } else {
      ++i;
      ++j;
    }
  }
  return differ;
}

ceres::Solver::Options solver_options(int max_iterations, double tolerance) {
  ceres::Solver::Options options;
  // Dense normal equations: a few dozen parameters and thousands of residuals, with scaled,
  // O(1) parameters, so squaring the condition number is harmless and twice as fast as QR.
  options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  options.max_num_iterations = max_iterations;
  options.function_tolerance = tolerance;
  options.gradient_tolerance = tolerance;
  options.parameter_tolerance = tolerance;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  options.num_threads = 1;
  return options;
}

bool finite_state(const ParameterState& s) {
  const auto ok = [](double x) { return std::isfinite(x); };
  if (!ok(s.m[0]) || !ok(s.nu[0]) || !ok(s.nu_ms[0]) || !ok(s.beta_over_nu[0]) ||
      !ok(s.beta_ms_over_nu_ms[0]) || !ok(s.omega[0])) {
    return false;
  }
  for (const auto& shape : s.shape) {
    for (const double c : shape) {
      if (!ok(c)) return false;
    }
  }
  for (const auto& corrections : s.corrections) {
    for (const double c : corrections) {
      if (!ok(c)) return false;
    }
  }
  return true;
}

int terms_of(int observable, const FitSettings& settings) {
  return observable == index_of(Observable::kF) ? settings.f_terms : settings.strain_terms;
}

// Fewer than two sizes of a fitted observable among `points`: the name of the first such.
const char* thin_observable(const std::vector<FitPoint>& points, const FitSpec& spec) {
  for (const Observable o : kAllObservables) {
    if (spec.has(o) && count_sizes(points, index_of(o)) < 2) return observable_name(o);
  }
  return nullptr;
}

struct StartRecord {
  ParameterState state;
  CollapseProblem::Outcome outcome;
};

struct Multistart {
  bool has_best = false;
  ParameterState best;
  CollapseProblem::Outcome best_outcome;
  int n = 0;
  int n_converged = 0;
  int n_agreed = 0;
  int best_index = -1;
  std::string last_message;
};

bool agrees(const ParameterState& a, const ParameterState& b,
            const std::array<bool, kNumParameters>& free, double cost_a, double cost_b) {
  if (!(std::fabs(cost_a - cost_b) <= kAgreeCost * std::max(cost_b, 1.0))) return false;
  if (!(std::fabs(a.m[0] - b.m[0]) <= kAgreeMu)) return false;
  const auto close = [](double x, double y, double rel) {
    return std::fabs(x - y) <= rel * std::max(1.0, std::fabs(y));
  };
  if (free[1] && !close(a.nu[0], b.nu[0], kAgreeRelative)) return false;
  if (free[2] && !close(a.beta_over_nu[0], b.beta_over_nu[0], kAgreeRelative)) return false;
  if (free[3] && !close(a.nu_ms[0], b.nu_ms[0], kAgreeRelative)) return false;
  if (free[4] && !close(a.beta_ms_over_nu_ms[0], b.beta_ms_over_nu_ms[0], kAgreeRelative)) {
    return false;
  }
  if (free[5] && !close(a.omega[0], b.omega[0], kAgreeOmega)) return false;
  return true;
}

// Cost above which a start is abandoned, given the best converged cost so far: well above it
// (half as much again, plus a few units of chi2 so that near-equal minima are not cut).
double abandon_threshold(double best_cost) {
  return std::isfinite(best_cost) ? 1.5 * best_cost + 5.0 : std::numeric_limits<double>::infinity();
}

Multistart summarize(const std::vector<StartRecord>& records, const FitSpec& spec) {
  Multistart result;
  result.n = static_cast<int>(records.size());
  const StartRecord* best = nullptr;
  for (const StartRecord& r : records) {
    result.last_message = r.outcome.message;
    if (!r.outcome.usable || r.outcome.abandoned) continue;
    if (r.outcome.converged) ++result.n_converged;
    const bool better =
        best == nullptr || (r.outcome.converged && !best->outcome.converged) ||
        (r.outcome.converged == best->outcome.converged && r.outcome.cost < best->outcome.cost);
    if (better) best = &r;
  }
  if (best == nullptr) return result;
  result.best_index = static_cast<int>(best - records.data());
  result.has_best = true;
  result.best = best->state;
  result.best_outcome = best->outcome;
  const std::array<bool, kNumParameters> free = free_parameters(spec);
  for (const StartRecord& r : records) {
    if (r.outcome.usable && r.outcome.converged &&
        agrees(r.state, best->state, free, r.outcome.cost, best->outcome.cost)) {
      ++result.n_agreed;
    }
  }
  return result;
}

// The starting points: the centre, then quasi-random points around it with shapes from the
// linear fits at their (mu_c, nu).
std::vector<ParameterState> make_starts(const CollapseProblem& problem,
                                        const ParameterState& centre, const FitSpec& spec,
                                        const FitSettings& settings) {
  std::vector<ParameterState> starts;
  const int n_starts = std::max(1, settings.n_starts);
  for (int k = 0; k < n_starts; ++k) {
    ParameterState s = centre;
    if (k > 0) {
      s.m[0] += (2.0 * halton(k, 2) - 1.0) * kStartMuSpread;
      s.nu[0] *= std::exp((2.0 * halton(k, 3) - 1.0) * std::log(kStartNuFactor));
      s.nu_ms[0] *= std::exp((2.0 * halton(k, 5) - 1.0) * std::log(kStartNuFactor));
      if (spec.corrections == Corrections::kFitted) {
        s.omega[0] =
            kStartOmegaMin * std::exp(halton(k, 7) * std::log(kStartOmegaMax / kStartOmegaMin));
      }
      for (auto& c : s.corrections) c.fill(0.0);
      for (const Observable o : kAllObservables) {
        if (!spec.has(o)) continue;
        const int i = index_of(o);
        linear_shape_fit(problem.points(), i, terms_of(i, settings), o != Observable::kF,
                         settings.bounds, s);
      }
    }
    starts.push_back(s);
  }
  return starts;
}

// Solves every start in turn; a start still far above the best converged cost after
// kAbandonAfter iterations is abandoned (and does not agree).
std::vector<StartRecord> solve_starts(CollapseProblem& problem,
                                      const std::vector<ParameterState>& starts,
                                      const FitSettings& settings) {
  std::vector<StartRecord> records;
  double best = std::numeric_limits<double>::infinity();
  for (const ParameterState& s : starts) {
    const CollapseProblem::Outcome outcome =
        problem.solve(s, settings.max_iterations, abandon_threshold(best));
    if (outcome.converged) best = std::min(best, outcome.cost);
    records.push_back({problem.state(), outcome});
  }
  return records;
}

// Overlap of the x ranges of two sizes of one observable: none means no collapse is tested.
bool sizes_overlap(const std::vector<FitPoint>& points, int observable, const ParameterState& s,
                   int terms) {
  std::map<double, std::pair<double, double>> ranges;
  const ModelCoefficients c = s.coefficients(observable, terms);
  for (const FitPoint& p : points) {
    if (p.observable != observable) continue;
    const double x = scaled_x(c, p);
    auto [it, inserted] = ranges.try_emplace(p.log_l, x, x);
    if (!inserted) {
      it->second.first = std::min(it->second.first, x);
      it->second.second = std::max(it->second.second, x);
    }
  }
  for (auto a = ranges.begin(); a != ranges.end(); ++a) {
    for (auto b = std::next(a); b != ranges.end(); ++b) {
      const double low = std::max(a->second.first, b->second.first);
      const double high = std::min(a->second.second, b->second.second);
      if (high > low) return true;
    }
  }
  return false;
}

}  // namespace

const char* corrections_name(Corrections c) {
  switch (c) {
    case Corrections::kNone:
      return "none";
    case Corrections::kFitted:
      return "fitted";
    case Corrections::kFixedOmega:
      return "fixed_omega";
  }
  return "?";
}

const char* status_name(FitStatus s) {
  switch (s) {
    case FitStatus::kConverged:
      return "converged";
    case FitStatus::kAtBound:
      return "at_bound";
    case FitStatus::kPoor:
      return "poor";
    case FitStatus::kFailed:
      return "failed";
  }
  return "?";
}

std::string FitSpec::observables_label() const {
  std::string label;
  for (const Observable o : kAllObservables) {
    if (!has(o)) continue;
    if (!label.empty()) label += "+";
    label += observable_name(o);
  }
  return label;
}

std::string FitSpec::id() const {
  return observables_label() + "/" + corrections_name(corrections) +
         "/N_min=" + std::to_string(n_min) + "/x=" + format(x_window, 6);
}

std::array<bool, kNumParameters> free_parameters(const FitSpec& spec) {
  std::array<bool, kNumParameters> free{};
  const bool f = spec.has(Observable::kF);
  const bool slip = spec.has(Observable::kGammaSlip);
  const bool ms = spec.has(Observable::kGammaMs);
  free[0] = f || slip || ms;
  free[1] = f || slip;
  free[2] = slip;
  free[3] = ms;
  free[4] = ms;
  free[5] = spec.corrections == Corrections::kFitted && free[0];
  return free;
}

// ---- CollapseProblem ----------------------------------------------------------------------

CollapseProblem::CollapseProblem(const ScaledAxes& axes, const FitSpec& spec,
                                 const FitSettings& settings, std::vector<FitPoint> points)
    : axes_(axes), spec_(spec), settings_(settings), points_(std::move(points)) {
  build();
}

CollapseProblem::~CollapseProblem() = default;

void CollapseProblem::build() {
  ceres::Problem::Options options;
  problem_ = std::make_unique<ceres::Problem>(options);
  ceres::Problem& p = *problem_;
  const int f = index_of(Observable::kF);
  const int slip = index_of(Observable::kGammaSlip);
  const int ms = index_of(Observable::kGammaMs);
  m_min_ = INFINITY;
  m_max_ = -INFINITY;
  for (const FitPoint& point : points_) {
    m_min_ = std::min(m_min_, point.u);
    m_max_ = std::max(m_max_, point.u);
  }
  // One residual block per observable (points are sorted by observable).
  std::size_t begin = 0;
  while (begin < points_.size()) {
    std::size_t end = begin;
    while (end < points_.size() && points_[end].observable == points_[begin].observable) ++end;
    const int o = points_[begin].observable;
    const int n = static_cast<int>(end - begin);
    const FitPoint* first = points_.data() + begin;
    if (o == f) {
      p.AddResidualBlock(make_fraction_cost(settings_.f_terms, first, n), nullptr, state_.m,
                         state_.nu, state_.shape[0].data(), state_.corrections[0].data(),
                         state_.omega);
    } else if (o == slip) {
      p.AddResidualBlock(make_strain_cost(settings_.strain_terms, first, n), nullptr, state_.m,
                         state_.nu, state_.beta_over_nu, state_.shape[1].data(),
                         state_.corrections[1].data(), state_.omega);
    } else {
      p.AddResidualBlock(make_strain_cost(settings_.strain_terms, first, n), nullptr, state_.m,
                         state_.nu_ms, state_.beta_ms_over_nu_ms, state_.shape[2].data(),
                         state_.corrections[2].data(), state_.omega);
    }
    begin = end;
  }
  if (points_.empty()) return;
  const Bounds& b = settings_.bounds;
  const auto bound = [&](double* block, double low, double high) {
    if (!p.HasParameterBlock(block)) return;
    p.SetParameterLowerBound(block, 0, low);
    p.SetParameterUpperBound(block, 0, high);
  };
  bound(state_.m, m_min_, m_max_);
  bound(state_.nu, b.nu_min, b.nu_max);
  bound(state_.nu_ms, b.nu_min, b.nu_max);
  bound(state_.beta_over_nu, b.beta_over_nu_min, b.beta_over_nu_max);
  bound(state_.beta_ms_over_nu_ms, b.beta_over_nu_min, b.beta_over_nu_max);
  if (spec_.corrections == Corrections::kFitted) {
    bound(state_.omega, b.omega_min, b.omega_max);
  } else {
    p.SetParameterBlockConstant(state_.omega);
  }
  if (spec_.corrections == Corrections::kNone) {
    for (int o : {f, slip, ms}) {
      double* block = state_.corrections[static_cast<std::size_t>(o)].data();
      if (p.HasParameterBlock(block)) p.SetParameterBlockConstant(block);
    }
  }
  std::vector<double*> blocks;
  p.GetParameterBlocks(&blocks);
  n_free_ = 0;
  for (double* block : blocks) {
    if (!p.IsParameterBlockConstant(block)) n_free_ += p.ParameterBlockSize(block);
  }
}

void CollapseProblem::clamp(ParameterState& s) const {
  const Bounds& b = settings_.bounds;
  if (m_min_ <= m_max_) s.m[0] = std::clamp(s.m[0], m_min_, m_max_);
  s.nu[0] = std::clamp(s.nu[0], b.nu_min, b.nu_max);
  s.nu_ms[0] = std::clamp(s.nu_ms[0], b.nu_min, b.nu_max);
  s.beta_over_nu[0] = std::clamp(s.beta_over_nu[0], b.beta_over_nu_min, b.beta_over_nu_max);
  s.beta_ms_over_nu_ms[0] =
      std::clamp(s.beta_ms_over_nu_ms[0], b.beta_over_nu_min, b.beta_over_nu_max);
  if (spec_.corrections == Corrections::kFitted) {
    s.omega[0] = std::clamp(s.omega[0], b.omega_min, b.omega_max);
  } else if (spec_.corrections == Corrections::kFixedOmega) {
    s.omega[0] = settings_.omega_fixed;
  } else {
    for (auto& c : s.corrections) c.fill(0.0);
  }
  // Shape coefficients beyond the fitted terms stay zero.
  for (int o = 0; o < kNumObservables; ++o) {
    auto& shape = s.shape[static_cast<std::size_t>(o)];
    for (int k = terms_of(o, settings_); k < kMaxShapeTerms; ++k) {
      shape[static_cast<std::size_t>(k)] = 0.0;
    }
  }
}

namespace {

class AbandonCallback : public ceres::IterationCallback {
 public:
  explicit AbandonCallback(double threshold) : threshold_(threshold) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    if (summary.iteration >= CollapseProblem::kAbandonAfter && summary.cost > threshold_) {
      abandoned_ = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  bool abandoned() const { return abandoned_; }

 private:
  double threshold_;
  bool abandoned_ = false;
};

}  // namespace

CollapseProblem::Outcome CollapseProblem::solve(const ParameterState& start, int max_iterations,
                                                double abandon_above, double tolerance) {
  Outcome outcome;
  state_ = start;
  clamp(state_);
  if (points_.empty()) {
    outcome.message = "no points";
    return outcome;
  }
  if (!finite_state(state_)) {
    outcome.message = "non-finite start";
    return outcome;
  }
  ceres::Solver::Options options = solver_options(max_iterations, tolerance);
  AbandonCallback abandon(abandon_above);
  if (std::isfinite(abandon_above)) options.callbacks.push_back(&abandon);
  ceres::Solver::Summary summary;
  ceres::Solve(options, problem_.get(), &summary);
  outcome.abandoned = abandon.abandoned();
  outcome.converged = summary.termination_type == ceres::CONVERGENCE && !outcome.abandoned;
  outcome.cost = summary.final_cost;
  outcome.iterations = static_cast<int>(summary.iterations.size());
  outcome.message = summary.message;
  outcome.usable = summary.termination_type != ceres::FAILURE &&
                   summary.termination_type != ceres::USER_FAILURE && std::isfinite(outcome.cost) &&
                   finite_state(state_);
  if (!outcome.usable) outcome.converged = false;
  if (outcome.abandoned) outcome.message = "abandoned: cost above the best start's";
  return outcome;
}

bool CollapseProblem::covariance(std::array<double, kNumParameters>& sigma, std::string& why) {
  sigma.fill(std::numeric_limits<double>::quiet_NaN());
  ceres::Covariance::Options options;
  options.algorithm_type = ceres::DENSE_SVD;
  options.null_space_rank = 0;
  options.num_threads = 1;
  ceres::Covariance covariance(options);
  std::array<double*, kNumParameters> blocks = {
      state_.m,    state_.nu, state_.beta_over_nu, state_.nu_ms, state_.beta_ms_over_nu_ms,
      state_.omega};
  std::vector<std::pair<const double*, const double*>> pairs;
  for (double* block : blocks) {
    if (problem_->HasParameterBlock(block) && !problem_->IsParameterBlockConstant(block)) {
      pairs.emplace_back(block, block);
    }
  }
  if (pairs.empty()) {
    why = "no free parameters";
    return false;
  }
  // Ceres's own test (DENSE_SVD, null_space_rank 0): the smallest eigenvalue of J^T J over the
  // largest must exceed min_reciprocal_condition_number. Done here first, so that a singular
  // Jacobian becomes a status instead of an ERROR line from Ceres's log.
  {
    std::vector<double*> all;
    problem_->GetParameterBlocks(&all);
    ceres::Problem::EvaluateOptions evaluate;
    for (double* block : all) {
      if (!problem_->IsParameterBlockConstant(block)) evaluate.parameter_blocks.push_back(block);
    }
    ceres::CRSMatrix crs;
    double cost = 0.0;
    if (!problem_->Evaluate(evaluate, &cost, nullptr, nullptr, &crs)) {
      why = "the Jacobian cannot be evaluated at the solution";
      return false;
    }
    Eigen::MatrixXd jacobian = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
    for (int row = 0; row < crs.num_rows; ++row) {
      for (int k = crs.rows[static_cast<std::size_t>(row)];
           k < crs.rows[static_cast<std::size_t>(row) + 1]; ++k) {
        jacobian(row, crs.cols[static_cast<std::size_t>(k)]) =
            crs.values[static_cast<std::size_t>(k)];
      }
    }
    const Eigen::VectorXd singular = Eigen::JacobiSVD<Eigen::MatrixXd>(jacobian).singularValues();
    const double largest = singular.size() > 0 ? singular(0) : 0.0;
    const double smallest = singular.size() > 0 ? singular(singular.size() - 1) : 0.0;
    if (!(largest > 0.0) ||
        !(smallest * smallest >= options.min_reciprocal_condition_number * largest * largest)) {
      why = "the Jacobian is rank-deficient at the solution";
      return false;
    }
  }
  if (!covariance.Compute(pairs, problem_.get())) {
    why = "the Jacobian is rank-deficient at the solution";
    return false;
  }
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    double* block = blocks[i];
    if (!problem_->HasParameterBlock(block) || problem_->IsParameterBlockConstant(block)) continue;
    double variance = 0.0;
    if (!covariance.GetCovarianceBlock(block, block, &variance) || !(variance >= 0.0)) {
      why = "the covariance is not positive";
      return false;
    }
    sigma[i] = std::sqrt(variance);
  }
  return true;
}

// ---- fit_collapse ---------------------------------------------------------------------------

void fill_values(FitResult& result, const ScaledAxes& axes) {
  const std::array<bool, kNumParameters> free = free_parameters(result.spec);
  for (const Parameter p : kAllParameters) {
    ParameterEstimate& e = result[p];
    const std::size_t i = static_cast<std::size_t>(index_of(p));
    e.fitted = free[i];
    e.fixed = p == Parameter::kOmega && result.spec.corrections == Corrections::kFixedOmega;
    e.value = (e.fitted || e.fixed) && result.has_solution
                  ? result.state.physical(p, axes)
                  : std::numeric_limits<double>::quiet_NaN();
  }
}

namespace {

void assess(FitResult& r, CollapseProblem& problem, const PreparedGroup& group,
            const FitSettings& settings, const CollapseProblem::Outcome& final_outcome) {
  const ScaledAxes& axes = problem.axes();
  const std::vector<FitPoint>& points = problem.points();
  r.state = problem.state();
  r.has_solution = final_outcome.usable;
  r.iterations = final_outcome.iterations;
  r.termination = final_outcome.message;
  fill_values(r, axes);
  r.n_points.fill(0);
  std::set<std::int64_t> sizes;
  for (const FitPoint& p : points) {
    ++r.n_points[static_cast<std::size_t>(p.observable)];
    sizes.insert(
        group.rows[static_cast<std::size_t>(p.observable)][static_cast<std::size_t>(p.row)].N);
  }
  r.sizes.assign(sizes.begin(), sizes.end());
  r.L_min = smallest_size(group, r.spec.window());
  r.n_free = problem.n_free();
  r.dof = static_cast<int>(points.size()) - r.n_free;
  r.chi2 = 2.0 * final_outcome.cost;
  r.chi2_per_dof = r.dof > 0 ? r.chi2 / r.dof : std::numeric_limits<double>::quiet_NaN();
  const auto fail = [&](const std::string& why) {
    r.status = FitStatus::kFailed;
    r.reason = why;
  };
  if (!final_outcome.usable) return fail("solver: " + final_outcome.message);
  if (!final_outcome.converged) return fail("did not converge: " + final_outcome.message);
  if (r.dof <= 0) {
    return fail("no degrees of freedom (" + std::to_string(points.size()) + " points, " +
                std::to_string(r.n_free) + " parameters)");
  }
  if (const char* thin = thin_observable(points, r.spec)) {
    return fail(std::string("the window holds fewer than two sizes of ") + thin);
  }
  for (const Observable o : kAllObservables) {
    const int i = index_of(o);
    if (r.spec.has(o) && !sizes_overlap(points, i, r.state, terms_of(i, settings))) {
      return fail(std::string("degenerate collapse: no two sizes of ") + observable_name(o) +
                  " overlap in x");
    }
  }
  if (r.spec.has(Observable::kF)) {
    double low = INFINITY;
    double high = -INFINITY;
    for (const FitPoint& p : points) {
      if (p.observable != index_of(Observable::kF)) continue;
      low = std::min(low, p.value);
      high = std::max(high, p.value);
    }
    if (!(high - low >= kMinFSpan)) {
      return fail("degenerate collapse: F only spans [" + format(low) + ", " + format(high) +
                  "] inside the window, the transition is not covered");
    }
  }
  std::array<double, kNumParameters> sigma{};
  std::string why;
  if (!problem.covariance(sigma, why)) return fail("degenerate collapse: " + why);
  const double scale = std::sqrt(r.chi2_per_dof);
  for (const Parameter p : kAllParameters) {
    ParameterEstimate& e = r[p];
    if (!e.fitted) continue;
    const double s = sigma[static_cast<std::size_t>(index_of(p))] * scale;
    e.error_covariance = p == Parameter::kMuC ? s * axes.mu_width : s;
    e.error = e.error_covariance;
  }

  // Bounds.
  const Bounds& b = settings.bounds;
  double mu_low = INFINITY;
  double mu_high = -INFINITY;
  for (const FitPoint& p : points) {
    mu_low = std::min(mu_low, axes.mu_c_of(p.u));
    mu_high = std::max(mu_high, axes.mu_c_of(p.u));
  }
  const std::array<std::pair<double, double>, kNumParameters> ranges = {
      std::pair{mu_low, mu_high},
      std::pair{b.nu_min, b.nu_max},
      std::pair{b.beta_over_nu_min, b.beta_over_nu_max},
      std::pair{b.nu_min, b.nu_max},
      std::pair{b.beta_over_nu_min, b.beta_over_nu_max},
      std::pair{b.omega_min, b.omega_max}};
  std::string bound_reason;
  for (const Parameter p : kAllParameters) {
    ParameterEstimate& e = r[p];
    if (!e.fitted) continue;
    const auto [low, high] = ranges[static_cast<std::size_t>(index_of(p))];
    const double tolerance = kBoundTolerance * (high - low);
    const bool at_low = e.value <= low + tolerance;
    const bool at_high = e.value >= high - tolerance;
    if (at_low || at_high) {
      e.at_bound = true;
      e.error = std::numeric_limits<double>::quiet_NaN();
      if (!bound_reason.empty()) bound_reason += "; ";
      bound_reason += std::string(parameter_name(p)) + " at its " + (at_low ? "lower" : "upper") +
                      " bound " + format(at_low ? low : high);
      if (p == Parameter::kOmega) bound_reason += " (corrections not resolved by the data)";
      if (p == Parameter::kMuC) bound_reason += " (the edge of the fitted mu range)";
    }
  }
  if (!bound_reason.empty()) {
    r.status = FitStatus::kAtBound;
    r.reason = bound_reason;
    return;
  }

  // Monotone f over the window.
  if (r.spec.has(Observable::kF)) {
    const int f = index_of(Observable::kF);
    const ModelCoefficients c = r.state.coefficients(f, settings.f_terms);
    double low = INFINITY;
    double high = -INFINITY;
    for (const FitPoint& p : points) {
      if (p.observable != f) continue;
      const double x = scaled_x(c, p);
      low = std::min(low, x);
      high = std::max(high, x);
    }
    for (int k = 0; k < kMonotoneSamples; ++k) {
      const double x = low + (high - low) * k / (kMonotoneSamples - 1);
      double derivative = 0.0;
      double power = 1.0;
      for (int j = 1; j < settings.f_terms; ++j) {
        derivative += j * c.shape[static_cast<std::size_t>(j)] * power;
        power *= x;
      }
      if (!(derivative > 0.0)) {
        r.status = FitStatus::kPoor;
        r.reason = "the fitted f is not monotone at x = " + format(x) + " inside the window";
        return;
      }
    }
  }
  std::vector<std::int64_t> runs;
  for (const FitPoint& p : points) {
    runs.push_back(
        group.rows[static_cast<std::size_t>(p.observable)][static_cast<std::size_t>(p.row)].n_runs);
  }
  std::nth_element(runs.begin(), runs.begin() + static_cast<std::ptrdiff_t>(runs.size() / 2),
                   runs.end());
  const std::int64_t median_runs = runs[runs.size() / 2];
  if (median_runs < kReliableRuns) {
    r.status = FitStatus::kPoor;
    r.reason = "the fitted rows come from a median of " + std::to_string(median_runs) +
               " runs: their standard errors, and so chi2 and the parameter errors, are "
               "unreliable below " +
               std::to_string(kReliableRuns) + " runs";
    return;
  }
  std::string summary = "chi2/dof " + format(r.chi2_per_dof, 3) + " over " +
                        std::to_string(points.size()) + " points, " +
                        std::to_string(r.starts_agreed) + " of " + std::to_string(r.starts) +
                        " starts agree";
  if (r.chi2_per_dof > settings.max_chi2_per_dof) {
    r.status = FitStatus::kPoor;
    r.reason = "chi2/dof " + format(r.chi2_per_dof, 3) + " is above " +
               format(settings.max_chi2_per_dof) +
               ": the scaling form does not describe these data within their errors";
    return;
  }
  r.status = FitStatus::kConverged;
  r.reason = summary;
}

}  // namespace

FitResult fit_collapse(const PreparedGroup& group, const GroupStart& start, const FitSpec& spec,
                       const FitSettings& settings, const ParameterState* warm,
                       std::unique_ptr<CollapseProblem>* problem_out) {
  FitResult result;
  result.spec = spec;
  if (problem_out) problem_out->reset();
  const auto fail = [&](const std::string& why) {
    result.status = FitStatus::kFailed;
    result.reason = why;
    return result;
  };
  if (spec.observables_label().empty()) return fail("no observables to fit");
  if (!start.ok) {
    std::string why = "no automatic start";
    for (const std::string& note : start.notes) why += ": " + note;
    return fail(why);
  }
  std::set<std::int64_t> sizes;
  for (const Observable o : kAllObservables) {
    if (!spec.has(o)) continue;
    const int i = index_of(o);
    if (!group.present[static_cast<std::size_t>(i)]) {
      return fail(std::string("no ") + observable_name(o) + " table for this group");
    }
    int n = 0;
    for (const std::int64_t size : group.usable_sizes(i)) {
      if (size < spec.n_min) continue;
      sizes.insert(size);
      ++n;
    }
    if (n < 2) {
      return fail(std::string(observable_name(o)) + " has usable rows at " + std::to_string(n) +
                  " size(s) with N >= " + std::to_string(spec.n_min) +
                  "; a collapse needs at least two");
    }
  }
  if (spec.corrections != Corrections::kNone && sizes.size() < 3) {
    return fail("corrections to scaling need at least three sizes, there are " +
                std::to_string(sizes.size()));
  }

  ParameterState base = warm ? *warm : start.state;
  if (spec.corrections == Corrections::kFixedOmega) base.omega[0] = settings.omega_fixed;
  if (spec.corrections == Corrections::kNone || !warm) {
    for (auto& c : base.corrections) c.fill(0.0);
  }
  std::vector<FitPoint> points = select_points(group, start.axes, spec.window(), base);
  if (const char* thin = thin_observable(points, spec)) {
    return fail(std::string("the |x| <= ") + format(spec.x_window) +
                " window at the start holds fewer than two sizes of " + thin);
  }
  auto problem = std::make_unique<CollapseProblem>(start.axes, spec, settings, std::move(points));
  std::vector<StartRecord> records =
      solve_starts(*problem, make_starts(*problem, base, spec, settings), settings);
  Multistart multistart = summarize(records, spec);
  if (!multistart.has_best) {
    result.starts = multistart.n;
    return fail("no start reached a usable solution: " + multistart.last_message);
  }
  ParameterState best = multistart.best;
  bool window_moved = false;
  int iteration = 0;
  for (; iteration < settings.window_iterations; ++iteration) {
    std::vector<FitPoint> next = select_points(group, start.axes, spec.window(), best);
    // Settled when at most 2 points or 1% of them (kWindowSlack) change: a point on the
    // window edge may otherwise flip in and out forever.
    const std::size_t differ = point_difference(next, problem->points());
    if (differ == 0 ||
        differ <= std::max<std::size_t>(2, static_cast<std::size_t>(kWindowSlack * next.size()))) {
      break;
    }
    if (thin_observable(next, spec) != nullptr) {
      result.notes.push_back(
          "the window at the solution would hold fewer than two sizes; kept "
          "the previous window");
      break;
    }
    auto moved = std::make_unique<CollapseProblem>(start.axes, spec, settings, std::move(next));
    const CollapseProblem::Outcome outcome = moved->solve(best, settings.max_iterations);
    if (!outcome.usable) {
      result.notes.push_back("the fit on the moved window failed; kept the previous window");
      break;
    }
    problem = std::move(moved);
    best = problem->state();
    window_moved = true;
  }
  result.window_iterations = iteration;
  if (iteration == settings.window_iterations) {
    result.notes.push_back("the window was still changing after " + std::to_string(iteration) +
                           " refits");
  }
  if (window_moved) {
    // Each start's end point, polished on the final window (most are at the best already), so
    // that the agreement refers to the reported fit.
    // The winner's place goes to the window-iterated solution.
    std::vector<ParameterState> ends;
    ends.push_back(best);
    for (std::size_t k = 0; k < records.size(); ++k) {
      if (static_cast<int>(k) != multistart.best_index) ends.push_back(records[k].state);
    }
    records = solve_starts(*problem, ends, settings);
    multistart = summarize(records, spec);
  }
  result.starts = multistart.n;
  result.starts_converged = multistart.n_converged;
  result.starts_agreed = multistart.n_agreed;
  if (!multistart.has_best) return fail("no start reached a usable solution on the final window");
  const CollapseProblem::Outcome final_outcome =
      problem->solve(multistart.best, settings.max_iterations);
  assess(result, *problem, group, settings, final_outcome);
  // Distinct other minima.
  const std::array<bool, kNumParameters> free = free_parameters(spec);
  std::vector<const StartRecord*> others;
  for (const StartRecord& r : records) {
    if (!r.outcome.converged || !r.outcome.usable) continue;
    if (agrees(r.state, problem->state(), free, r.outcome.cost, final_outcome.cost)) continue;
    bool duplicate = false;
    for (const StartRecord* o : others) {
      duplicate = duplicate || agrees(r.state, o->state, free, r.outcome.cost, o->outcome.cost);
    }
    if (!duplicate) others.push_back(&r);
  }
  std::sort(others.begin(), others.end(), [](const StartRecord* a, const StartRecord* b) {
    return a->outcome.cost < b->outcome.cost;
  });
  for (const StartRecord* o : others) {
    if (result.alternatives.size() >= FitResult::kMaxAlternatives) break;
    FitResult::Alternative a;
    a.chi2 = 2.0 * o->outcome.cost;
    for (const Parameter p : kAllParameters) {
      a.values[static_cast<std::size_t>(index_of(p))] = o->state.physical(p, start.axes);
    }
    result.alternatives.push_back(a);
  }
  if (result.starts >= 4 && result.starts_agreed <= 1 && result.status != FitStatus::kFailed) {
    result.notes.push_back("only one of " + std::to_string(result.starts) +
                           " starts reached this minimum");
  }
  if (problem_out) *problem_out = std::move(problem);
  return result;
}

void check_alternatives(FitResult& r) {
  if (r.status != FitStatus::kConverged || r.alternatives.empty()) return;
  constexpr std::array<Parameter, 5> kCritical = {Parameter::kMuC, Parameter::kNu,
                                                  Parameter::kBetaOverNu, Parameter::kNuMs,
                                                  Parameter::kBetaMsOverNuMs};
  std::vector<double> ratios;
  for (const Parameter p : kCritical) {
    const ParameterEstimate& e = r[p];
    if (e.fitted && std::isfinite(e.error_bootstrap) && e.error_covariance > 0.0) {
      const double ratio = e.error_bootstrap / e.error_covariance;
      ratios.push_back(ratio * ratio);
    }
  }
  double kappa = 1.0;
  if (!ratios.empty()) {
    std::nth_element(ratios.begin(),
                     ratios.begin() + static_cast<std::ptrdiff_t>(ratios.size() / 2), ratios.end());
    kappa = std::max(1.0, ratios[ratios.size() / 2]);
  }
  for (const FitResult::Alternative& a : r.alternatives) {
    const double delta = (a.chi2 - r.chi2) / kappa;
    if (!(delta <= 4.0)) continue;
    for (const Parameter p : kCritical) {
      const ParameterEstimate& e = r[p];
      if (!e.fitted) continue;
      const double difference =
          std::fabs(a.values[static_cast<std::size_t>(index_of(p))] - e.value);
      if (!(difference > e.error)) continue;
      r.status = FitStatus::kPoor;
      r.reason = std::string("ambiguous: another minimum with ") + parameter_name(p) + " = " +
                 format(a.values[static_cast<std::size_t>(index_of(p))]) + " (this fit " +
                 format(e.value) + " +- " + format(e.error, 2) + ") has chi2 larger by only " +
                 format(a.chi2 - r.chi2, 3) + " (" + format(delta, 2) +
                 " in units of the run-correlated errors); the data do not tell the minima apart";
      return;
    }
  }
}

}  // namespace fits
