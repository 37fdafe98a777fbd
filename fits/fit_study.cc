#include "fits/fit_study.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <sstream>

namespace fits {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::array<Parameter, 5> kCritical = {Parameter::kMuC, Parameter::kNu,
                                                Parameter::kBetaOverNu, Parameter::kNuMs,
                                                Parameter::kBetaMsOverNuMs};

std::string format(double x, int precision = 4) {
  std::ostringstream s;
  s.precision(precision);
  s << x;
  return s.str();
}

// Largest disagreement between two fits in units of the combined error, and which parameter;
// infinity if an error is missing.
std::pair<double, Parameter> disagreement(const FitResult& a, const FitResult& b) {
  double worst = 0.0;
  Parameter which = Parameter::kMuC;
  for (const Parameter p : kCritical) {
    if (!a[p].fitted || !b[p].fitted) continue;
    const double s = std::hypot(a[p].error, b[p].error);
    const double z = std::isfinite(s) && s > 0.0 ? std::fabs(a[p].value - b[p].value) / s
                                                 : std::numeric_limits<double>::infinity();
    if (!(z <= worst)) {
      worst = z;
      which = p;
    }
  }
  return {worst, which};
}

}  // namespace

std::vector<std::int64_t> automatic_n_min(const std::vector<std::int64_t>& sizes, int min_sizes) {
  std::vector<std::int64_t> values;
  for (std::size_t k = 0; k < sizes.size(); ++k) {
    if (static_cast<int>(sizes.size() - k) >= min_sizes) values.push_back(sizes[k]);
  }
  if (values.empty() && !sizes.empty()) values.push_back(sizes.front());
  return values;
}

Selection choose_n_min(const std::vector<FitResult>& fits, const std::vector<int>& series,
                       double agreement_sigma) {
  Selection s;
  if (series.empty()) {
    s.why = "no fits";
    return s;
  }
  s.observables = fits[static_cast<std::size_t>(series.front())].spec.observables_label();
  s.corrections = fits[static_cast<std::size_t>(series.front())].spec.corrections;
  std::vector<int> converged;
  for (const int i : series) {
    if (fits[static_cast<std::size_t>(i)].status == FitStatus::kConverged) converged.push_back(i);
  }
  if (converged.empty()) {
    s.why = "no fit of this series converged (see their statuses)";
    return s;
  }
  std::string first_rejection;
  for (std::size_t k = 0; k < converged.size(); ++k) {
    const FitResult& candidate = fits[static_cast<std::size_t>(converged[k])];
    bool agrees = true;
    for (std::size_t j = k + 1; j < converged.size() && agrees; ++j) {
      const FitResult& later = fits[static_cast<std::size_t>(converged[j])];
      const auto [z, p] = disagreement(candidate, later);
      if (z > agreement_sigma) {
        agrees = false;
        if (first_rejection.empty()) {
          first_rejection = "N_min=" + std::to_string(candidate.spec.n_min) +
                            " differs from N_min=" + std::to_string(later.spec.n_min) + " in " +
                            parameter_name(p) + " by " + format(z, 3) + " sigma";
        }
      }
    }
    if (!agrees) continue;
    s.found = true;
    s.fit = converged[k];
    s.n_min = candidate.spec.n_min;
    const std::size_t later = converged.size() - k - 1;
    s.plateau = later > 0;
    if (later > 0) {
      s.why = "smallest N_min whose fit agrees within " + format(agreement_sigma) +
              " sigma with the " + std::to_string(later) + " converged fit(s) at larger N_min";
    } else {
      s.why = "the largest N_min with a converged fit";
    }
    if (!first_rejection.empty()) s.why += "; smaller N_min rejected: " + first_rejection;
    const int skipped = static_cast<int>(series.size() - converged.size());
    if (skipped > 0) {
      s.why += "; " + std::to_string(skipped) +
               " fit(s) of the sweep did not converge and were "
               "not compared";
    }
    for (std::size_t j = k; j < converged.size(); ++j) s.variants.push_back(converged[j]);
    return s;
  }
  return s;  // unreachable: the last converged fit always qualifies
}

namespace {

void fill_systematic(Selection& s, const std::vector<FitResult>& fits) {
  s.systematic.fill(kNaN);
  if (!s.found) return;
  for (const Parameter p : kAllParameters) {
    if (!fits[static_cast<std::size_t>(s.fit)][p].fitted) continue;
    double low = INFINITY;
    double high = -INFINITY;
    for (const int i : s.variants) {
      const ParameterEstimate& e = fits[static_cast<std::size_t>(i)][p];
      if (!e.fitted || !std::isfinite(e.value)) continue;
      low = std::min(low, e.value);
      high = std::max(high, e.value);
    }
    // A single variant has no spread to report.
    s.systematic[static_cast<std::size_t>(index_of(p))] =
        high >= low && s.variants.size() >= 2 ? 0.5 * (high - low) : kNaN;
  }
}

}  // namespace

GroupResult fit_group(const Group& group, const RunLayer* layer, const StudyOptions& options) {
  GroupResult out;
  out.key = group.key;
  PreparedGroup prepared = prepare_group(group, options.data);
  out.sizes = prepared.sizes;
  out.present = prepared.present;
  out.counts = prepared.counts;
  if (prepared.sizes.size() < 2) {
    out.refused = true;
    out.refusal = "a collapse needs at least two system sizes with usable rows; this group has " +
                  std::to_string(prepared.sizes.size()) + " (of " +
                  std::to_string(group.sizes().size()) + " in the tables)";
    for (const Observable o : kAllObservables) {
      const RowCounts& c = prepared.counts[static_cast<std::size_t>(index_of(o))];
      if (c.total == 0) continue;
      out.refusal += std::string("; ") + observable_name(o) + ": " + std::to_string(c.usable) +
                     " of " + std::to_string(c.total) + " rows usable";
      if (c.no_error > 0) {
        out.refusal += ", " + std::to_string(c.no_error) + " without a standard error from " +
                       std::to_string(options.data.min_runs) + " or more runs (--min-runs)";
      }
      if (c.out_of_range > 0)
        out.refusal += ", " + std::to_string(c.out_of_range) + " out of range";
      if (c.censored > 0) out.refusal += ", " + std::to_string(c.censored) + " censored";
    }
    return out;
  }
  StartOptions start_options;
  start_options.x_window = options.x_window;
  start_options.f_terms = options.fit.f_terms;
  start_options.strain_terms = options.fit.strain_terms;
  start_options.bounds = options.fit.bounds;
  out.start = find_start(prepared, start_options);
  if (!out.start.ok) {
    out.refused = true;
    out.refusal = "no automatic start";
    for (const std::string& note : out.start.notes) out.refusal += ": " + note;
    return out;
  }

  // Error method.
  GroupRuns runs;
  switch (options.bootstrap_choice) {
    case BootstrapChoice::kNone:
      out.bootstrap_method = BootstrapMethod::kNone;
      break;
    case BootstrapChoice::kParametric:
      out.bootstrap_method = BootstrapMethod::kParametric;
      break;
    case BootstrapChoice::kAuto:
    case BootstrapChoice::kRuns:
      if (layer == nullptr) {
        out.bootstrap_method = BootstrapMethod::kParametric;
        out.bootstrap_note =
            "no per-run layer (per_run.h5): parametric bootstrap from the table "
            "errors, which ignores the correlation of rows within runs";
      } else if (auto why = link_run_layer(prepared, *layer, options.data, runs)) {
        out.bootstrap_method = BootstrapMethod::kParametric;
        out.bootstrap_note = "per-run layer not used (" + *why + "): parametric bootstrap";
      } else {
        out.bootstrap_method = BootstrapMethod::kRuns;
      }
      break;
  }
  if (options.bootstrap <= 0) out.bootstrap_method = BootstrapMethod::kNone;
  if (out.bootstrap_method == BootstrapMethod::kRuns) {
    for (const EnsembleRuns* e : runs.ensembles) out.bootstrap_runs.push_back({e->N, e->seeds});
  }

  // Observable sets.
  std::vector<std::array<bool, kNumObservables>> sets;
  std::array<bool, kNumObservables> joint{};
  int n_joint = 0;
  for (int o = 0; o < kNumObservables; ++o) {
    joint[static_cast<std::size_t>(o)] = options.observables[static_cast<std::size_t>(o)] &&
                                         prepared.present[static_cast<std::size_t>(o)];
    n_joint += joint[static_cast<std::size_t>(o)];
  }
  if (n_joint == 0) {
    out.refused = true;
    out.refusal = "none of the requested observables has a table for this group";
    return out;
  }
  sets.push_back(joint);
  if (options.separate && n_joint > 1) {
    for (int o = 0; o < kNumObservables; ++o) {
      if (!joint[static_cast<std::size_t>(o)]) continue;
      std::array<bool, kNumObservables> single{};
      single[static_cast<std::size_t>(o)] = true;
      sets.push_back(single);
    }
  }
  std::vector<Corrections> corrections;
  if (options.without_corrections) corrections.push_back(Corrections::kNone);
  if (options.with_corrections) {
    corrections.push_back(options.fix_omega ? Corrections::kFixedOmega : Corrections::kFitted);
  }
  out.n_min_values =
      options.n_min.empty() ? automatic_n_min(prepared.sizes, options.min_sizes) : options.n_min;
  std::sort(out.n_min_values.begin(), out.n_min_values.end());

  // The sweep.
  std::vector<std::unique_ptr<CollapseProblem>> problems;
  std::map<std::string, int> series_key;  // "set/corrections" -> series index
  std::vector<std::vector<int>> series;
  for (const auto& set : sets) {
    for (const Corrections c : corrections) {
      std::vector<int> members;
      for (const std::int64_t n_min : out.n_min_values) {
        FitSpec spec;
        spec.observables = set;
        spec.n_min = n_min;
        spec.x_window = options.x_window;
        spec.corrections = c;
        const ParameterState* warm = nullptr;
        if (c != Corrections::kNone) {
          for (const FitResult& f : out.fits) {
            if (f.spec.observables == set && f.spec.n_min == n_min &&
                f.spec.corrections == Corrections::kNone && f.spec.x_window == spec.x_window &&
                f.has_solution) {
              warm = &f.state;
            }
          }
        }
        std::unique_ptr<CollapseProblem> problem;
        FitResult result = fit_collapse(prepared, out.start, spec, options.fit, warm, &problem);
        out.fits.push_back(std::move(result));
        problems.push_back(std::move(problem));
        members.push_back(static_cast<int>(out.fits.size() - 1));
      }
      series.push_back(members);
    }
  }
  const auto bootstrap_fits = [&](std::size_t first) {
    if (out.bootstrap_method == BootstrapMethod::kNone) return;
    std::vector<BootstrapTarget> targets;
    for (std::size_t i = first; i < out.fits.size(); ++i) {
      if (problems[i]) targets.push_back({problems[i].get(), &out.fits[i]});
    }
    if (targets.empty()) return;
    // One replicate stream per group, from the seed and the group's key (bit pattern of p~,
    // so it is the same on every platform).
    std::uint64_t p_bits = 0;
    std::memcpy(&p_bits, &group.key.p_tilde, sizeof p_bits);
    const std::uint64_t seed = options.seed ^ (static_cast<std::uint64_t>(group.key.d) << 56) ^
                               (p_bits * 0x9E3779B97F4A7C15ULL);
    ReplicateSource source(prepared, out.bootstrap_method,
                           out.bootstrap_method == BootstrapMethod::kRuns ? &runs : nullptr,
                           options.data, seed, needed_rows(prepared, targets));
    run_bootstrap(source, targets, options.bootstrap, options.fit);
  };
  bootstrap_fits(0);
  for (FitResult& f : out.fits) check_alternatives(f);

  // N_min choice per series; window sweep on the joint series.
  for (std::size_t k = 0; k < series.size(); ++k) {
    Selection s = choose_n_min(out.fits, series[k], options.agreement_sigma);
    if (s.observables.empty() && !series[k].empty()) {
      s.observables =
          out.fits[static_cast<std::size_t>(series[k].front())].spec.observables_label();
      s.corrections = out.fits[static_cast<std::size_t>(series[k].front())].spec.corrections;
    }
    out.selections.push_back(std::move(s));
  }
  const std::size_t before_windows = out.fits.size();
  for (Selection& s : out.selections) {
    if (!s.found) continue;
    // Copies: out.fits grows below.
    const FitSpec chosen_spec = out.fits[static_cast<std::size_t>(s.fit)].spec;
    const ParameterState chosen_state = out.fits[static_cast<std::size_t>(s.fit)].state;
    if (chosen_spec.observables != joint) continue;
    for (const double window : options.window_sweep) {
      if (window == options.x_window) continue;
      FitSpec spec = chosen_spec;
      spec.x_window = window;
      std::unique_ptr<CollapseProblem> problem;
      FitResult result =
          fit_collapse(prepared, out.start, spec, options.fit, &chosen_state, &problem);
      out.fits.push_back(std::move(result));
      problems.push_back(std::move(problem));
    }
  }
  bootstrap_fits(before_windows);
  for (std::size_t i = before_windows; i < out.fits.size(); ++i) check_alternatives(out.fits[i]);
  for (Selection& s : out.selections) {
    if (!s.found) continue;
    const FitResult& chosen = out.fits[static_cast<std::size_t>(s.fit)];
    for (std::size_t i = before_windows; i < out.fits.size(); ++i) {
      const FitResult& f = out.fits[i];
      if (f.spec.observables == chosen.spec.observables &&
          f.spec.corrections == chosen.spec.corrections && f.spec.n_min == chosen.spec.n_min &&
          f.status == FitStatus::kConverged) {
        s.variants.push_back(static_cast<int>(i));
      }
    }
    fill_systematic(s, out.fits);
  }

  // Headline (see the header).
  int plain = -1;
  int corrected = -1;
  for (std::size_t i = 0; i < out.selections.size(); ++i) {
    const Selection& s = out.selections[i];
    if (!s.found || out.fits[static_cast<std::size_t>(s.fit)].spec.observables != joint) continue;
    (s.corrections == Corrections::kNone ? plain : corrected) = static_cast<int>(i);
  }
  const auto plateau = [&](int i) {
    return i >= 0 && out.selections[static_cast<std::size_t>(i)].plateau;
  };
  if (plateau(plain)) {
    out.headline = plain;
    out.headline_why = "the joint fit without corrections to scaling is reported";
  } else if (plateau(corrected)) {
    out.headline = corrected;
    out.headline_why =
        "the fits without corrections show no plateau in N_min; the fit with "
        "corrections to scaling, which does, is reported";
  } else if (plain >= 0 || corrected >= 0) {
    out.headline = plain >= 0 ? plain : corrected;
    out.headline_why = std::string(
                           "no N_min plateau in either series (the result may still "
                           "depend on N_min); the fit ") +
                       (plain >= 0 ? "without" : "with") + " corrections is reported";
  } else {
    out.headline_why = "no joint fit converged at any N_min: no result is reported";
  }
  if (out.headline >= 0) {
    // Compare with the other corrections setting at the same N_min and window.
    const FitResult& a = out.fits[static_cast<std::size_t>(
        out.selections[static_cast<std::size_t>(out.headline)].fit)];
    const FitResult* check = nullptr;
    for (const FitResult& f : out.fits) {
      if (f.spec.observables == joint && f.spec.corrections != a.spec.corrections &&
          f.spec.n_min == a.spec.n_min && f.spec.x_window == a.spec.x_window) {
        check = &f;
      }
    }
    const char* other = a.spec.corrections == Corrections::kNone ? "with" : "without";
    if (check == nullptr) {
      out.headline_why += std::string(" (no fit ") + other + " corrections to compare)";
    } else if (check->status != FitStatus::kConverged) {
      out.headline_why += std::string("; the fit ") + other + " corrections at the same N_min is " +
                          status_name(check->status) + " (" + check->reason + ")";
    } else {
      const auto [z, p] = disagreement(a, *check);
      out.headline_why += z <= options.agreement_sigma
                              ? std::string("; the fit ") + other +
                                    " corrections at the same N_min agrees within " +
                                    format(options.agreement_sigma) + " sigma"
                              : std::string("; the fit ") + other +
                                    " corrections at the same N_min differs (" + parameter_name(p) +
                                    " by " + format(z, 3) + " sigma)";
    }
  }
  return out;
}

}  // namespace fits
