#include "reports/report.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "common/text_hash.h"
#include "reports/fit_summary.h"
#include "reports/report_tables.h"
#include "yieldscale/version.h"

namespace reports {

namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

using detail::emit;
using detail::fmt;
using detail::markdown;
using detail::read_text;
using detail::Table;
using detail::with_error;

// The paper's values (Thompson & Clark 2019), where it gives them.
struct PaperValues {
  int d;
  double p_tilde;  // NaN: any pressure
  double mu_c, nu_slip, beta_over_nu, nu_ms, beta_ms_over_nu_ms;
};
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Figs. 3 and 5 give fits at p~ = 0.05; the text gives nu_slip 1.1 +- 0.1 (2D), 0.8 +- 0.03
// (3D), beta_slip/nu_slip -1 +- 0.1 (2D), -1.3 +- 0.1 (3D) and nu_ms about 1.8 at every p~.
const PaperValues kPaper[] = {
    {2, 0.05, 0.061, 1.09, -1.05, 1.8, 0.25},
    {3, 0.05, 0.074, 0.832, -1.37, kNaN, kNaN},
    {2, kNaN, kNaN, 1.1, -1.0, 1.8, kNaN},
    {3, kNaN, kNaN, 0.8, -1.3, kNaN, kNaN},
};

const PaperValues* paper_for(int d, double p) {
  for (const auto& v : kPaper) {
    if (v.d == d && std::isfinite(v.p_tilde) && std::abs(v.p_tilde - p) < 1e-12) return &v;
  }
  for (const auto& v : kPaper) {
    if (v.d == d && !std::isfinite(v.p_tilde)) return &v;
  }
  return nullptr;
}

}  // namespace

ReportResult build_report(const ReportInputs& in, const fs::path& out) {
  ReportResult result;
  fs::create_directories(out / "tables");
  fs::create_directories(out / "figures");
  const fs::path tables_json = in.tables / "tables.json";
  if (!fs::exists(tables_json)) {
    throw ReportError(in.tables.string() +
                      ": no tables.json (run `yieldscale analyze` first; it writes the tables)");
  }
  Json tables;
  try {
    tables = Json::parse(read_text(tables_json));
  } catch (const Json::exception& e) {
    throw ReportError(tables_json.string() + ": not valid JSON: " + e.what());
  }

  std::ostringstream md;
  md << "# " << in.title << "\n\n";
  md << "- built by yieldscale " << yieldscale::kProgramVersion << ", commit "
     << yieldscale::kGitRevision << "\n";
  if (!in.study_file.empty() && fs::exists(in.study_file)) {
    md << "- study file: `" << in.study_file.string() << "` (hash "
       << common::text_hash(read_text(in.study_file)) << ")\n";
  }
  md << "- tables: `" << in.tables.string() << "` (analysed by "
     << tables.value("/program/version"_json_pointer, std::string("?")) << ", commit "
     << tables.value("/program/git_revision"_json_pointer, std::string("?")) << ")\n";
  if (tables.contains("settings")) {
    const auto& s = tables["settings"];
    md << "- analysis: gamma_cut = " << s.value("gamma_cut", kNaN) << ", mu grid "
       << s.value("mu_min", kNaN) << " to " << s.value("mu_max", kNaN) << " step "
       << s.value("mu_step", kNaN) << "\n";
  }
  md << "\n";

  // Runs behind every number.
  Table runs{{"d", "p~", "N", "runs", "states"}, {}};
  std::map<std::pair<int, double>, long long> runs_per_group;
  for (const auto& e : tables.value("ensembles", Json::array())) {
    const int d = e.value("d", 0);
    const double p = e.value("p_tilde", kNaN);
    runs.rows.push_back({std::to_string(d), fmt(p), std::to_string(e.value("N", 0)),
                         std::to_string(e.value("n_runs", 0)),
                         std::to_string(e.value("n_states", 0LL))});
    runs_per_group[{d, p}] += e.value("n_runs", 0);
  }
  md << "## Runs\n\nEvery table and fit below rests on these ensembles.\n\n"
     << markdown(runs) << "\n";
  emit(runs, out, "runs", "Runs per ensemble");

  // Fits.
  std::vector<GroupFit> groups;
  if (!in.fit_json.empty() && fs::exists(in.fit_json)) {
    groups = read_fit_summary(in.fit_json);
  } else {
    result.warnings.push_back("no fit.json: critical parameters not reported");
  }
  Table params{{"d", "p~", "mu_c", "nu_slip", "beta/nu", "nu_ms", "beta_ms/nu_ms", "omega",
                "chi2/dof", "status", "N_min", "runs"},
               {}};
  Table paper{{"d", "p~", "quantity", "this work", "paper"}, {}};
  Json params_json = {{"groups", Json::array()}};
  for (const auto& g : groups) {
    const GroupFit::Fit* h = g.headline();
    auto get = [&](const char* k) { return h ? h->parameter(k) : Estimate{}; };
    params.rows.push_back(
        {std::to_string(g.d), fmt(g.p_tilde), with_error(get("mu_c")), with_error(get("nu")),
         with_error(get("beta_over_nu")), with_error(get("nu_ms")),
         with_error(get("beta_ms_over_nu_ms")), with_error(get("omega")),
         h ? fmt(h->chi2_per_dof, 3) : "-", h ? h->status : (g.refused ? "refused" : "-"),
         h ? std::to_string(h->n_min) : "-", std::to_string(runs_per_group[{g.d, g.p_tilde}])});
    Json pj = {{"d", g.d}, {"p_tilde", g.p_tilde}};
    for (const auto& [key, name] : std::vector<std::pair<const char*, const char*>>{
             {"mu_c", "mu_c"},
             {"nu", "nu_slip"},
             {"beta_over_nu", "beta_over_nu"},
             {"nu_ms", "nu_ms"},
             {"beta_ms_over_nu_ms", "beta_ms_over_nu_ms"}}) {
      const Estimate e = get(key);
      if (std::isfinite(e.value)) {
        pj[name] = e.value;
        if (std::isfinite(e.error)) pj[std::string(name) + "_error"] = e.error;
      }
    }
    params_json["groups"].push_back(pj);
    if (const PaperValues* pv = paper_for(g.d, g.p_tilde)) {
      const std::pair<const char*, double> quantities[] = {
          {"mu_c", pv->mu_c},
          {"nu", pv->nu_slip},
          {"beta_over_nu", pv->beta_over_nu},
          {"nu_ms", pv->nu_ms},
          {"beta_ms_over_nu_ms", pv->beta_ms_over_nu_ms}};
      for (const auto& [k, v] : quantities) {
        if (std::isfinite(v)) {
          paper.rows.push_back({std::to_string(g.d), fmt(g.p_tilde),
                                std::string(k) == "nu" ? "nu_slip" : k, with_error(get(k)),
                                fmt(v, 3)});
        }
      }
    }
  }
  md << "## Critical parameters\n\n"
        "Headline fit per (d, p~): errors are bootstrap errors over runs where the per-run layer "
        "allows it (see fit.json for the method of each), statuses as the fitter reports them "
        "(a fit that is not `converged` is shown, never trusted).\n\n"
     << markdown(params) << "\n";
  for (const auto& g : groups) {
    if (g.refused) {
      md << "- d = " << g.d << ", p~ = " << fmt(g.p_tilde) << ": the fitter refused: " << g.refusal
         << "\n";
    } else if (!g.headline()) {
      md << "- d = " << g.d << ", p~ = " << fmt(g.p_tilde)
         << ": no fit converged (see the N_min comparison for each fit's status and reason)\n";
    }
  }
  md << "\n";
  emit(params, out, "critical_parameters", "Critical parameters per (d, p~)");
  if (!paper.rows.empty()) {
    md << "### Beside the paper\n\nThompson & Clark (2019): 2D p~ = 0.05: mu_c = 0.061, "
          "nu_slip = 1.09, beta_slip/nu_slip = -1.05, nu_ms = 1.8, beta_ms/nu_ms = 0.25; 3D "
          "p~ = 0.05: mu_c = 0.074, nu_slip = 0.832, beta_slip/nu_slip = -1.37; at every p~ "
          "nu_slip = 1.1 +- 0.1 (2D), 0.8 +- 0.03 (3D), beta_slip/nu_slip = -1 +- 0.1 (2D), "
          "-1.3 +- 0.1 (3D), nu_ms about 1.8.\n\n"
       << markdown(paper) << "\n";
    emit(paper, out, "paper_comparison", "This work beside the paper");
  }
  Table nmin{{"d", "p~", "observables", "corrections", "N_min", "mu_c", "nu_slip", "nu_ms",
              "chi2/dof", "status"},
             {}};
  for (const auto& g : groups) {
    for (const auto& f : g.fits) {
      nmin.rows.push_back({std::to_string(g.d), fmt(g.p_tilde), f.observables, f.corrections,
                           std::to_string(f.n_min), with_error(f.parameter("mu_c")),
                           with_error(f.parameter("nu")), with_error(f.parameter("nu_ms")),
                           fmt(f.chi2_per_dof, 3),
                           f.status + (f.reason.empty() ? "" : " (" + f.reason + ")")});
    }
  }
  if (!nmin.rows.empty()) {
    md << "## N_min comparison\n\nEvery fit of the N_min sweep, with and without corrections "
          "to scaling.\n\n"
       << markdown(nmin) << "\n";
    for (const auto& g : groups) {
      if (!g.choice.empty())
        md << "- d = " << g.d << ", p~ = " << fmt(g.p_tilde) << ": " << g.choice << "\n";
    }
    md << "\n";
    emit(nmin, out, "n_min_comparison", "Fits across N_min");
  }
  {
    std::ofstream pj(out / "params.json");
    pj << params_json.dump(2) << "\n";
  }

  // Figures.
  if (in.figures) {
    const fs::path script = fs::path(YS_SOURCE_DIR) / "reports" / "figures.py";
    const std::string cmd = "/usr/bin/python3 '" + script.string() + "' --tables '" +
                            in.tables.string() + "' --figdata '" + in.figure_data.string() +
                            "' --params '" + (out / "params.json").string() + "' --out '" +
                            (out / "figures").string() + "' 2>&1";
    FILE* pipe = popen(cmd.c_str(), "r");
    std::string output;
    char buf[512];
    while (pipe && std::fgets(buf, sizeof buf, pipe)) output += buf;
    const int status = pipe ? pclose(pipe) : -1;
    if (status != 0) {
      throw ReportError("figures failed (" + cmd + "):\n" + output);
    }
    std::istringstream lines(output);
    std::string name;
    while (std::getline(lines, name)) {
      if (name.size() > 4 && name.substr(name.size() - 4) == ".png") result.figures.push_back(name);
    }
    md << "## Figures\n\n";
    const std::pair<const char*, const char*> captions[] = {
        {"fig1ab", "Packings at the lowest and highest p~ (Fig. 1a,b)"},
        {"fig1c", "Stress ratio against strain, single runs of two sizes (Fig. 1c)"},
        {"fig2", "Excess contacts against strain and against p~ (Fig. 2)"},
        {"fig3", "F(mu), unscaled and collapsed (Fig. 3a,d)"},
        {"fig4", "<gamma_slip>, unscaled and collapsed (Fig. 3b,e)"},
        {"fig5", "<gamma_ms>, unscaled and collapsed (Fig. 3c,f)"},
        {"fig6", "mu_c and nu_slip against p~, and the phase diagram (Fig. 6)"}};
    for (const auto& f : result.figures) {
      std::string caption = f;
      for (const auto& [prefix, text] : captions) {
        if (f.rfind(prefix, 0) == 0) caption = text;
      }
      md << "![" << caption << "](figures/" << f << ")\n\n*" << caption << ": `" << f << "`*\n\n";
    }
  }
  if (!result.warnings.empty()) {
    md << "## Notes\n\n";
    for (const auto& w : result.warnings) md << "- " << w << "\n";
  }
  result.markdown = out / "report.md";
  std::ofstream(result.markdown) << md.str();
  return result;
}

}  // namespace reports
