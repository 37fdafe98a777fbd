#include "fits/fit_output.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "common/format.h"
#include "common/json_writer.h"

namespace fits {
namespace {

constexpr const char* kFractionForm = "F = erfc(P(x_eff)) / 2, P(x) = sum_k c_k x^k";
constexpr const char* kStrainForm =
    "<gamma> = (L/L_ref)^(beta/nu) exp(Q(x_eff) + c_a lambda), Q(x) = sum_k c_k x^k";
constexpr const char* kScaledForm =
    "x = (mu - mu_c) (L/L_ref)^(1/nu) / w, x_eff = x (1 + c_w lambda) + c_s lambda, "
    "lambda = (L/L_min)^(-omega)";

std::string format(double x, int precision = 4) {
  std::ostringstream s;
  s.precision(precision);
  s << x;
  return s.str();
}

void observables_array(common::JsonWriter& json, const std::array<bool, kNumObservables>& set) {
  json.begin_array();
  for (const Observable o : kAllObservables) {
    if (set[static_cast<std::size_t>(index_of(o))]) json.value(observable_name(o));
  }
  json.end_array();
}

void sizes_array(common::JsonWriter& json, const std::vector<std::int64_t>& sizes) {
  json.begin_array();
  for (const std::int64_t n : sizes) json.value(n);
  json.end_array();
}

void write_settings(common::JsonWriter& json, const StudyOptions& o) {
  json.begin_object();
  json.key("observables");
  observables_array(json, o.observables);
  json.key("separate").value(o.separate);
  json.key("n_min");
  sizes_array(json, o.n_min);
  json.key("n_min_automatic").value(o.n_min.empty());
  json.key("min_sizes").value(o.min_sizes);
  json.key("x_window").value(o.x_window);
  json.key("window_sweep").begin_array();
  for (const double w : o.window_sweep) json.value(w);
  json.end_array();
  json.key("without_corrections").value(o.without_corrections);
  json.key("with_corrections").value(o.with_corrections);
  json.key("fix_omega").value(o.fix_omega);
  json.key("omega_fixed").value(o.fit.omega_fixed);
  json.key("f_terms").value(o.fit.f_terms);
  json.key("strain_terms").value(o.fit.strain_terms);
  json.key("bounds").begin_object();
  json.key("nu").begin_array().value(o.fit.bounds.nu_min).value(o.fit.bounds.nu_max).end_array();
  json.key("beta_over_nu")
      .begin_array()
      .value(o.fit.bounds.beta_over_nu_min)
      .value(o.fit.bounds.beta_over_nu_max)
      .end_array();
  json.key("omega")
      .begin_array()
      .value(o.fit.bounds.omega_min)
      .value(o.fit.bounds.omega_max)
      .end_array();
  json.end_object();
  json.key("starts").value(o.fit.n_starts);
  json.key("max_chi2_per_dof").value(o.fit.max_chi2_per_dof);
  json.key("max_iterations").value(o.fit.max_iterations);
  json.key("min_runs").value(o.data.min_runs);
  json.key("max_censored_fraction").value(o.data.max_censored_fraction);
  json.key("bootstrap").value(o.bootstrap);
  const char* choice = "auto";
  if (o.bootstrap_choice == BootstrapChoice::kRuns) choice = "runs";
  if (o.bootstrap_choice == BootstrapChoice::kParametric) choice = "parametric";
  if (o.bootstrap_choice == BootstrapChoice::kNone) choice = "none";
  json.key("bootstrap_method").value(choice);
  json.key("seed").value(static_cast<std::int64_t>(o.seed));
  json.key("agreement_sigma").value(o.agreement_sigma);
  json.end_object();
}

void write_counts(common::JsonWriter& json, const RowCounts& c) {
  json.begin_object();
  json.key("total").value(c.total);
  json.key("usable").value(c.usable);
  json.key("floored").value(c.floored);
  json.key("no_error").value(c.no_error);
  json.key("not_finite").value(c.not_finite);
  json.key("out_of_range").value(c.out_of_range);
  json.key("censored").value(c.censored);
  json.end_object();
}

void write_parameters(common::JsonWriter& json, const FitResult& fit) {
  const bool failed = fit.status == FitStatus::kFailed;
  json.begin_object();
  for (const Parameter p : kAllParameters) {
    const ParameterEstimate& e = fit[p];
    json.key(parameter_name(p));
    if (!e.fitted && !e.fixed) {
      json.null();
      continue;
    }
    json.begin_object();
    const auto number = [&](const char* name, double x) {
      json.key(name);
      if (failed) {
        json.null();
      } else {
        json.value(x);
      }
    };
    number("value", e.value);
    number("error", e.error);
    number("error_bootstrap", e.error_bootstrap);
    number("error_covariance", e.error_covariance);
    number("bootstrap_mean", e.bootstrap_mean);
    number("bootstrap_std", e.bootstrap_std);
    json.key("bootstrap_values").begin_array();
    if (!failed) {
      for (const double x : e.bootstrap_values) json.value(x);  // NaN (not converged) as null
    }
    json.end_array();
    json.key("at_bound").value(e.at_bound);
    json.key("fixed").value(e.fixed);
    json.end_object();
  }
  json.end_object();
}

void write_scaling_functions(common::JsonWriter& json, const FitResult& fit,
                             const GroupResult& group, const StudyOptions* options) {
  json.begin_object();
  for (const Observable o : kAllObservables) {
    if (!fit.spec.has(o)) continue;
    const int i = index_of(o);
    const int terms = options == nullptr    ? kMaxShapeTerms
                      : o == Observable::kF ? options->fit.f_terms
                                            : options->fit.strain_terms;
    json.key(observable_name(o)).begin_object();
    json.key("form").value(o == Observable::kF ? kFractionForm : kStrainForm);
    json.key("x").value(kScaledForm);
    json.key("L_ref").value(group.start.axes.L_ref);
    json.key("w").value(group.start.axes.mu_width);
    json.key("L_min").value(fit.L_min);
    json.key("nu").value(fit.state.nu_of(i));
    json.key("coefficients").begin_array();
    for (int k = 0; k < terms; ++k) {
      json.value(fit.state.shape[static_cast<std::size_t>(i)][static_cast<std::size_t>(k)]);
    }
    json.end_array();
    json.key("corrections").begin_object();
    const auto& c = fit.state.corrections[static_cast<std::size_t>(i)];
    json.key("c_s").value(c[0]);
    json.key("c_w").value(c[1]);
    if (o != Observable::kF) json.key("c_a").value(c[2]);
    json.end_object();
    json.end_object();
  }
  json.end_object();
}

void write_fit(common::JsonWriter& json, const FitResult& fit, const GroupResult& group,
               const StudyOptions* options) {
  json.begin_object();
  json.key("id").value(fit.spec.id());
  json.key("observables");
  observables_array(json, fit.spec.observables);
  json.key("N_min").value(fit.spec.n_min);
  json.key("corrections").value(corrections_name(fit.spec.corrections));
  json.key("x_window").value(fit.spec.x_window);
  json.key("status").value(status_name(fit.status));
  json.key("reason").value(fit.reason);
  json.key("notes").begin_array();
  for (const std::string& n : fit.notes) json.value(n);
  json.end_array();
  json.key("chi2").value(fit.chi2);
  json.key("dof").value(fit.dof);
  json.key("chi2_per_dof").value(fit.chi2_per_dof);
  json.key("n_points").begin_object();
  for (const Observable o : kAllObservables) {
    if (fit.spec.has(o)) {
      json.key(observable_name(o)).value(fit.n_points[static_cast<std::size_t>(index_of(o))]);
    }
  }
  json.end_object();
  json.key("n_parameters").value(fit.n_free);
  json.key("sizes");
  sizes_array(json, fit.sizes);
  json.key("L_min").value(fit.L_min);
  json.key("starts").begin_object();
  json.key("total").value(fit.starts);
  json.key("converged").value(fit.starts_converged);
  json.key("agreed").value(fit.starts_agreed);
  json.end_object();
  json.key("error_method").value(fit.error_method);
  json.key("bootstrap").begin_object();
  json.key("requested").value(fit.bootstrap_requested);
  json.key("succeeded").value(fit.bootstrap_succeeded);
  json.end_object();
  json.key("parameters");
  write_parameters(json, fit);
  json.key("alternatives").begin_array();
  for (const FitResult::Alternative& a : fit.alternatives) {
    json.begin_object();
    json.key("chi2").value(a.chi2);
    for (const Parameter p : kAllParameters) {
      if (fit[p].fitted)
        json.key(parameter_name(p)).value(a.values[static_cast<std::size_t>(index_of(p))]);
    }
    json.end_object();
  }
  json.end_array();
  if (fit.status == FitStatus::kFailed && fit.has_solution) {
    json.key("diagnostic_values").begin_object();
    for (const Parameter p : kAllParameters) {
      if (fit[p].fitted || fit[p].fixed) json.key(parameter_name(p)).value(fit[p].value);
    }
    json.end_object();
  }
  if (fit.has_solution && fit.status != FitStatus::kFailed) {
    json.key("scaling_functions");
    write_scaling_functions(json, fit, group, options);
  }
  json.end_object();
}

void write_selection_body(common::JsonWriter& json, const Selection& s, const GroupResult& group) {
  json.key("observables").begin_array();
  if (s.fit >= 0) {
    for (const Observable o : kAllObservables) {
      if (group.fits[static_cast<std::size_t>(s.fit)].spec.has(o)) json.value(observable_name(o));
    }
  }
  json.end_array();
  json.key("observables_label").value(s.observables);
  json.key("corrections").value(corrections_name(s.corrections));
  json.key("N_min");
  if (s.found) {
    json.value(s.n_min);
  } else {
    json.null();
  }
  json.key("fit");
  if (s.found) {
    json.value(group.fits[static_cast<std::size_t>(s.fit)].spec.id());
  } else {
    json.null();
  }
  json.key("variants").begin_array();
  for (const int v : s.variants) json.value(group.fits[static_cast<std::size_t>(v)].spec.id());
  json.end_array();
  json.key("parameters").begin_object();
  if (s.found) {
    const FitResult& f = group.fits[static_cast<std::size_t>(s.fit)];
    for (const Parameter p : kAllParameters) {
      if (!f[p].fitted && !f[p].fixed) continue;
      json.key(parameter_name(p)).begin_object();
      json.key("value").value(f[p].value);
      json.key("error").value(f[p].error);
      json.key("systematic").value(s.systematic[static_cast<std::size_t>(index_of(p))]);
      json.key("fixed").value(f[p].fixed);
      json.end_object();
    }
  }
  json.end_object();
}

}  // namespace

std::string format_with_error(double value, double error) {
  if (!std::isfinite(value)) return "—";
  if (!(std::isfinite(error) && error > 0.0)) return format(value, 5);
  const int exponent = static_cast<int>(std::floor(std::log10(error)));
  const int decimals = std::max(0, 1 - exponent);
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "%.*f ± %.*f", decimals, value, decimals, error);
  return buffer;
}

std::string fit_json(const std::vector<GroupResult>& groups, const OutputContext& context) {
  common::JsonWriter json;
  json.begin_object();
  json.key("format").value("yieldscale fit");
  json.key("format_version").value(1);
  json.key("program").begin_object();
  json.key("version").value(context.program_version);
  json.key("git_revision").value(context.git_revision);
  json.end_object();
  json.key("inputs").begin_object();
  json.key("tables_dir").value(context.tables_dir.string());
  json.key("files").begin_array();
  for (const Table* t : context.tables) {
    json.begin_object();
    json.key("name").value(t->source);
    json.key("rows").value(static_cast<std::int64_t>(t->rows.size()));
    json.key("fnv1a64").value(t->hash);
    json.end_object();
  }
  json.end_array();
  json.key("per_run_layer").begin_object();
  json.key("name").value("per_run.h5");
  json.key("present").value(context.per_run_layer_present);
  json.key("fnv1a64");
  if (context.per_run_layer_hash.empty()) {
    json.null();
  } else {
    json.value(context.per_run_layer_hash);
  }
  json.end_object();
  json.end_object();
  if (context.options) {
    json.key("settings");
    write_settings(json, *context.options);
  }
  json.key("groups").begin_array();
  for (const GroupResult& g : groups) {
    json.begin_object();
    json.key("d").value(g.key.d);
    json.key("p_tilde").value(g.key.p_tilde);
    json.key("sizes");
    sizes_array(json, g.sizes);
    json.key("refused").value(g.refused);
    json.key("refusal");
    if (g.refused) {
      json.value(g.refusal);
    } else {
      json.null();
    }
    json.key("rows").begin_object();
    for (const Observable o : kAllObservables) {
      if (!g.present[static_cast<std::size_t>(index_of(o))]) continue;
      json.key(observable_name(o));
      write_counts(json, g.counts[static_cast<std::size_t>(index_of(o))]);
    }
    json.end_object();
    json.key("start").begin_object();
    json.key("method").value(g.start.method);
    json.key("notes").begin_array();
    for (const std::string& n : g.start.notes) json.value(n);
    json.end_array();
    if (g.start.ok) {
      json.key("mu_c").value(g.start.axes.mu_c0);
      json.key("nu").value(g.start.state.nu[0]);
      json.key("nu_ms").value(g.start.state.nu_ms[0]);
      json.key("axes").begin_object();
      json.key("mu_c0").value(g.start.axes.mu_c0);
      json.key("mu_width").value(g.start.axes.mu_width);
      json.key("L_ref").value(g.start.axes.L_ref);
      json.end_object();
    }
    json.key("crossings").begin_array();
    for (const SizeCrossing& c : g.start.crossings) {
      json.begin_object();
      json.key("N").value(c.N);
      json.key("mu_half").value(c.mu_half);
      json.key("width").value(c.width);
      json.end_object();
    }
    json.end_array();
    json.end_object();
    json.key("error_method").value(bootstrap_method_name(g.bootstrap_method));
    json.key("error_note");
    if (g.bootstrap_note.empty()) {
      json.null();
    } else {
      json.value(g.bootstrap_note);
    }
    json.key("bootstrap_runs").begin_array();
    for (const auto& e : g.bootstrap_runs) {
      json.begin_object();
      json.key("N").value(e.N);
      json.key("seeds");
      sizes_array(json, e.seeds);
      json.end_object();
    }
    json.end_array();
    json.key("n_min_values");
    sizes_array(json, g.n_min_values);
    json.key("fits").begin_array();
    for (const FitResult& f : g.fits) write_fit(json, f, g, context.options);
    json.end_array();
    json.key("selections").begin_array();
    for (const Selection& s : g.selections) {
      json.begin_object();
      write_selection_body(json, s, g);
      json.key("why").value(s.why);
      json.end_object();
    }
    json.end_array();
    json.key("chosen");
    if (g.headline >= 0) {
      const Selection& s = g.selections[static_cast<std::size_t>(g.headline)];
      json.begin_object();
      write_selection_body(json, s, g);
      json.key("why").value(s.why + "; " + g.headline_why);
      json.end_object();
    } else {
      json.null();
    }
    json.key("chosen_why").value(g.headline_why);
    json.end_object();
  }
  json.end_array();
  json.end_object();
  return json.str();
}

std::string fit_markdown(const std::vector<GroupResult>& groups, const OutputContext& context) {
  std::ostringstream md;
  md << "# yieldscale fit\n\n";
  md << "Tables: `" << context.tables_dir.string() << "`";
  for (const Table* t : context.tables)
    md << ", " << t->source << " (" << t->rows.size() << " rows)";
  md << (context.per_run_layer_present ? ", per_run.h5" : "") << ". Program "
     << context.program_version << " (" << context.git_revision << ").\n\n";
  md << "Models: F = erfc(P(x))/2 and <gamma> = (L/L_ref)^(beta/nu) exp(Q(x)), x = (mu - mu_c) "
        "(L/L_ref)^(1/nu) / w; corrections to scaling (L/L_min)^(-omega) in the shift and width "
        "of x (and the amplitude of the strains). Errors: 68% intervals (see error method); "
        "systematic: half the spread over N_min >= the chosen one and the |x| windows.\n";
  for (const GroupResult& g : groups) {
    md << "\n## d = " << g.key.d << ", p~ = " << format(g.key.p_tilde, 6) << "\n\n";
    md << "Sizes:";
    for (const std::int64_t n : g.sizes) md << " " << n;
    md << ".\n\n";
    if (g.refused) {
      md << "**Refused:** " << g.refusal << "\n";
      continue;
    }
    md << "Start: " << g.start.method << ".\n\n";
    md << "Errors: " << bootstrap_method_name(g.bootstrap_method);
    if (!g.bootstrap_note.empty()) md << " (" << g.bootstrap_note << ")";
    md << ".\n\n";
    if (g.headline >= 0) {
      const Selection& s = g.selections[static_cast<std::size_t>(g.headline)];
      const FitResult& f = g.fits[static_cast<std::size_t>(s.fit)];
      md << "**Chosen:** " << s.observables << ", corrections " << corrections_name(s.corrections)
         << ", N_min = " << s.n_min << ", |x| <= " << format(f.spec.x_window) << ". " << s.why
         << "; " << g.headline_why << ".\n\n";
      md << "| parameter | value ± statistical | systematic |\n|---|---|---|\n";
      for (const Parameter p : kAllParameters) {
        if (!f[p].fitted && !f[p].fixed) continue;
        md << "| " << parameter_name(p) << " | " << format_with_error(f[p].value, f[p].error)
           << (f[p].fixed ? " (fixed)" : "") << " | "
           << format(s.systematic[static_cast<std::size_t>(index_of(p))], 2) << " |\n";
      }
      md << "\n";
    } else {
      md << "**No result:** " << g.headline_why << ".\n\n";
    }
    md << "### N_min selection\n\n";
    for (const Selection& s : g.selections) {
      md << "- " << s.observables << ", corrections " << corrections_name(s.corrections) << ": ";
      if (s.found) {
        md << "N_min = " << s.n_min << " (" << s.why << ")\n";
      } else {
        md << "none (" << s.why << ")\n";
      }
    }
    md << "\n### All fits\n\n";
    md << "| observables | corrections | N_min | abs(x) <= | mu_c | nu | beta/nu | nu_ms | "
          "beta_ms/nu_ms | omega | chi2/dof | starts | status |\n";
    md << "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const FitResult& f : g.fits) {
      md << "| " << f.spec.observables_label() << " | " << corrections_name(f.spec.corrections)
         << " | " << f.spec.n_min << " | " << format(f.spec.x_window) << " | ";
      for (const Parameter p : kAllParameters) {
        const ParameterEstimate& e = f[p];
        if (f.status == FitStatus::kFailed || (!e.fitted && !e.fixed)) {
          md << " | ";
          continue;
        }
        md << format_with_error(e.value, e.error) << (e.at_bound ? " (bound)" : "")
           << (e.fixed ? " (fixed)" : "") << " | ";
      }
      md << (f.status == FitStatus::kFailed ? "" : format(f.chi2_per_dof, 3)) << " | "
         << f.starts_agreed << "/" << f.starts << " | " << status_name(f.status) << " |\n";
    }
    bool any = false;
    for (const FitResult& f : g.fits) {
      if (f.status == FitStatus::kConverged && f.notes.empty()) continue;
      if (!any) md << "\nStatus reasons and notes:\n\n";
      any = true;
      md << "- `" << f.spec.id() << "` " << status_name(f.status) << ": " << f.reason;
      for (const std::string& n : f.notes) md << "; " << n;
      md << "\n";
    }
  }
  return md.str();
}

}  // namespace fits
