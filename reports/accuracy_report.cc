#include "reports/accuracy_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "common/text_hash.h"
#include "reports/fit_summary.h"
#include "reports/report_tables.h"
#include "yieldscale/version.h"

namespace reports {

namespace fs = std::filesystem;
using detail::emit;
using detail::fmt;
using detail::markdown;
using detail::read_text;
using detail::Table;
using detail::with_error;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A CSV file of our own making (no quoting): the header, then rows by column name.
struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;

  std::size_t column(const std::string& name, const fs::path& file) const {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end()) throw ReportError(file.string() + ": no column '" + name + "'");
    return static_cast<std::size_t>(it - header.begin());
  }
};

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) cells.push_back(cell);
  if (!line.empty() && line.back() == ',') cells.emplace_back();
  return cells;
}

Csv read_csv(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw ReportError(file.string() + ": cannot read");
  Csv csv;
  std::string line;
  if (!std::getline(in, line)) throw ReportError(file.string() + ": empty file");
  csv.header = split(line);
  std::size_t number = 1;
  while (std::getline(in, line)) {
    ++number;
    if (line.empty()) continue;
    auto cells = split(line);
    if (cells.size() != csv.header.size()) {
      throw ReportError(file.string() + ":" + std::to_string(number) + ": " +
                        std::to_string(cells.size()) + " cells, the header has " +
                        std::to_string(csv.header.size()));
    }
    csv.rows.push_back(std::move(cells));
  }
  return csv;
}

double to_number(const std::string& s) {
  if (s == "nan" || s.empty()) return kNaN;
  try {
    return std::stod(s);
  } catch (const std::exception&) {
    return kNaN;
  }
}

double median(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double max_finite(const std::vector<double>& v) {
  double m = kNaN;
  for (double x : v) {
    if (std::isfinite(x)) m = std::isfinite(m) ? std::max(m, x) : x;
  }
  return m;
}

struct VariantInfo {
  std::string name;
  bool reference = false;
  bool baseline = false;
  std::string method;
  double force_tol = kNaN, pressure_tol = kNaN, d_gamma = kNaN;
  bool extrapolate = true;

  std::string settings() const {
    return method + ", force_tol " + fmt(force_tol, 3) + ", pressure_tol " + fmt(pressure_tol, 3) +
           ", d_gamma " + fmt(d_gamma, 3) + (extrapolate ? "" : ", no predictor");
  }
};

// One row of runs.csv, the numbers the report uses.
struct RunRow {
  std::string variant;
  int d = 0;
  int N = 0;
  double p = 0.0;
  std::map<std::string, double> v;
};

using Group = std::pair<int, double>;  // (d, p~)

// F(mu) of one ensemble: the grid, the values and their run-to-run standard errors.
struct Curve {
  std::vector<double> mu, F, F_se;
};

// mu where F first falls to 1/2 (linear between grid points), NaN if it never does, and its
// standard error: F's error there over the slope of F.
struct Crossing {
  double mu = kNaN;
  double error = kNaN;
};

Crossing crossing(const Curve& c) {
  for (std::size_t i = 1; i < c.mu.size(); ++i) {
    if (c.F[i - 1] >= 0.5 && c.F[i] < 0.5) {
      const double t = (c.F[i - 1] - 0.5) / (c.F[i - 1] - c.F[i]);
      const double slope = (c.F[i - 1] - c.F[i]) / (c.mu[i] - c.mu[i - 1]);
      const double se = c.F_se[i - 1] + t * (c.F_se[i] - c.F_se[i - 1]);
      return {c.mu[i - 1] + t * (c.mu[i] - c.mu[i - 1]), se / slope};
    }
  }
  return {};
}

std::map<std::tuple<int, double, int>, Curve> read_f(const fs::path& file) {
  std::map<std::tuple<int, double, int>, Curve> out;
  if (!fs::exists(file)) return out;
  const Csv csv = read_csv(file);
  const std::size_t cd = csv.column("d", file), cn = csv.column("N", file),
                    cp = csv.column("p_tilde", file), cm = csv.column("mu", file),
                    cf = csv.column("F", file), ce = csv.column("F_se", file);
  for (const auto& r : csv.rows) {
    auto& c = out[{std::stoi(r[cd]), to_number(r[cp]), std::stoi(r[cn])}];
    c.mu.push_back(to_number(r[cm]));
    c.F.push_back(to_number(r[cf]));
    c.F_se.push_back(to_number(r[ce]));
  }
  return out;
}

struct Summary {
  std::string variant;
  int d = 0;
  double p = 0.0;
  int n_runs = 0;
  int n_max = 0;
  double cpu = kNaN, wall = kNaN, evals = kNaN;  // per unit strain at N_max, medians
  double speedup = kNaN;                         // median of reference CPU / CPU, all runs
  double max_dmu = kNaN, rms_dmu = kNaN, worst_dmu = kNaN;
  long long tracked = 0, located = 0, mislocated = 0, missed = 0, spurious = 0;
  double slip_ratio = kNaN;     // slips / reference slips, whole runs
  double f_shift = kNaN;        // mean over N of mu_50 - mu_50(ref)
  double f_shift_error = kNaN;  // its error if the two ensembles were independent (a bound)
  double f_max_diff = kNaN;     // max over N and mu of |F - F_ref|
  Estimate mu_c, mu_c_ref;
  bool acceptable = false;
  std::string why_not;

  double miss_fraction() const {
    return tracked > 0 ? static_cast<double>(missed + mislocated) / static_cast<double>(tracked)
                       : 0.0;
  }
};

std::string percent(double x) { return std::isfinite(x) ? fmt(100.0 * x, 3) + "%" : "-"; }

}  // namespace

ReportResult build_accuracy_report(const fs::path& workspace, const fs::path& out, bool figures) {
  ReportResult result;
  const fs::path acc = workspace / "accuracy";
  const fs::path runs_file = acc / "runs.csv";
  if (!fs::exists(runs_file)) {
    throw ReportError(runs_file.string() +
                      ": missing (an accuracy study writes it when its runs are complete)");
  }
  fs::create_directories(out / "tables");
  fs::create_directories(out / "figures");

  // Variants.
  std::vector<VariantInfo> variants;
  {
    const fs::path file = acc / "variants.csv";
    const Csv csv = read_csv(file);
    for (const auto& r : csv.rows) {
      VariantInfo v;
      v.name = r[csv.column("variant", file)];
      v.reference = r[csv.column("reference", file)] == "1";
      v.baseline = r[csv.column("baseline", file)] == "1";
      v.method = r[csv.column("method", file)];
      v.force_tol = to_number(r[csv.column("force_tol", file)]);
      v.pressure_tol = to_number(r[csv.column("pressure_tol", file)]);
      v.d_gamma = to_number(r[csv.column("d_gamma", file)]);
      v.extrapolate = r[csv.column("extrapolate", file)] == "1";
      variants.push_back(v);
    }
  }
  const auto ref_it = std::find_if(variants.begin(), variants.end(),
                                   [](const VariantInfo& v) { return v.reference; });
  if (ref_it == variants.end()) throw ReportError(acc.string() + ": no reference variant");
  const VariantInfo reference = *ref_it;
  const auto base_it = std::find_if(variants.begin(), variants.end(),
                                    [](const VariantInfo& v) { return v.baseline; });

  // Runs.
  std::vector<RunRow> runs;
  {
    const Csv csv = read_csv(runs_file);
    const std::size_t cv = csv.column("variant", runs_file), cd = csv.column("d", runs_file),
                      cn = csv.column("N", runs_file), cp = csv.column("p_tilde", runs_file);
    for (const auto& r : csv.rows) {
      RunRow row;
      row.variant = r[cv];
      row.d = std::stoi(r[cd]);
      row.N = std::stoi(r[cn]);
      row.p = to_number(r[cp]);
      for (std::size_t i = 0; i < csv.header.size(); ++i) row.v[csv.header[i]] = to_number(r[i]);
      runs.push_back(std::move(row));
    }
  }
  std::set<Group> groups;
  for (const auto& r : runs) groups.insert({r.d, r.p});

  // Per-variant F tables and fits.
  std::map<std::string, std::map<std::tuple<int, double, int>, Curve>> curves;
  std::map<std::string, std::vector<GroupFit>> fits;
  for (const auto& v : variants) {
    curves[v.name] = read_f(workspace / "tables" / v.name / "F.csv");
    const fs::path fj = workspace / "fit" / v.name / "fit.json";
    if (fs::exists(fj)) {
      fits[v.name] = read_fit_summary(fj);
    } else {
      result.warnings.push_back("no fit for variant " + v.name + " (" + fj.string() + ")");
    }
  }
  auto group_fit = [&](const std::string& variant, const Group& g) -> const GroupFit* {
    for (const auto& gf : fits[variant]) {
      if (gf.d == g.first && std::abs(gf.p_tilde - g.second) <= 1e-12 * g.second) return &gf;
    }
    return nullptr;
  };
  auto mu_c_of = [&](const std::string& variant, const Group& g) {
    const GroupFit* gf = group_fit(variant, g);
    if (gf != nullptr) {
      if (const auto* h = gf->headline()) return h->parameter("mu_c");
    }
    return Estimate{};
  };

  // Summaries per (variant, group); the reference gets its own row from the ref_* columns.
  std::vector<Summary> summaries;
  for (const auto& g : groups) {
    int n_max = 0;
    for (const auto& r : runs) {
      if (r.d == g.first && r.p == g.second) n_max = std::max(n_max, r.N);
    }
    for (const auto& v : variants) {
      Summary s;
      s.variant = v.name;
      s.d = g.first;
      s.p = g.second;
      s.n_max = n_max;
      std::vector<double> cpu, wall, evals, speed, max_dmu, rms_dmu;
      double slips = 0.0, ref_slips = 0.0;
      // The reference's cost: from the rows of one other variant (each carries it).
      const std::string source =
          v.reference ? (base_it != variants.end() && !base_it->reference ? base_it->name
                                                                          : variants.back().name)
                      : v.name;
      for (const auto& r : runs) {
        if (r.variant != source || r.d != g.first || r.p != g.second) continue;
        const auto at = [&](const char* k) { return r.v.at(k); };
        if (r.N == n_max) {
          cpu.push_back(at(v.reference ? "ref_cpu_per_strain" : "cpu_per_strain"));
          wall.push_back(at(v.reference ? "ref_wall_per_strain" : "wall_per_strain"));
          evals.push_back(at(v.reference ? "ref_evals_per_strain" : "evals_per_strain"));
        }
        if (v.reference) {
          ++s.n_runs;
          continue;
        }
        ++s.n_runs;
        speed.push_back(at("ref_cpu_per_strain") / at("cpu_per_strain"));
        max_dmu.push_back(at("max_dmu_before"));
        rms_dmu.push_back(at("rms_dmu_before"));
        s.tracked += static_cast<long long>(at("slips_tracked"));
        s.located += static_cast<long long>(at("located"));
        s.mislocated += static_cast<long long>(at("mislocated"));
        s.missed += static_cast<long long>(at("missed"));
        s.spurious += static_cast<long long>(at("spurious"));
        slips += at("slips");
        ref_slips += at("ref_slips");
      }
      s.cpu = median(cpu);
      s.wall = median(wall);
      s.evals = median(evals);
      if (v.reference) {
        s.speedup = 1.0;
        s.max_dmu = s.rms_dmu = s.worst_dmu = 0.0;
        s.slip_ratio = 1.0;
        s.f_shift = 0.0;
        s.f_max_diff = 0.0;
      } else {
        s.speedup = median(speed);
        s.max_dmu = median(max_dmu);
        s.rms_dmu = median(rms_dmu);
        s.worst_dmu = max_finite(max_dmu);
        s.slip_ratio = ref_slips > 0 ? slips / ref_slips : kNaN;
        // F(mu) against the reference's, ensemble by ensemble.
        std::vector<double> shifts;
        double variance = 0.0;
        double max_diff = kNaN;
        for (const auto& [key, c] : curves[v.name]) {
          if (std::get<0>(key) != g.first || std::get<1>(key) != g.second) continue;
          const auto rc = curves[reference.name].find(key);
          if (rc == curves[reference.name].end()) continue;
          const Crossing a = crossing(c);
          const Crossing b = crossing(rc->second);
          shifts.push_back(a.mu - b.mu);
          if (std::isfinite(a.mu - b.mu)) variance += a.error * a.error + b.error * b.error;
          for (std::size_t i = 0; i < c.mu.size() && i < rc->second.mu.size(); ++i) {
            if (c.mu[i] != rc->second.mu[i]) continue;
            const double d = std::abs(c.F[i] - rc->second.F[i]);
            max_diff = std::isfinite(max_diff) ? std::max(max_diff, d) : d;
          }
        }
        double sum = 0.0;
        int n = 0;
        for (double x : shifts) {
          if (std::isfinite(x)) {
            sum += x;
            ++n;
          }
        }
        s.f_shift = n > 0 ? sum / n : kNaN;
        s.f_shift_error = n > 0 ? std::sqrt(variance) / n : kNaN;
        s.f_max_diff = max_diff;
      }
      s.mu_c = mu_c_of(v.name, g);
      s.mu_c_ref = mu_c_of(reference.name, g);
      // Acceptance.
      std::vector<std::string> fails;
      if (!v.reference) {
        if (!(s.max_dmu <= kMaxMuError)) fails.push_back("mu error " + fmt(s.max_dmu, 2));
        if (!(std::abs(s.f_shift) <= kMaxFShift)) {
          // Within twice its error: the variant left the reference's path early, and the two
          // ensembles are nearly independent samples; a larger one would decide.
          const bool within = std::abs(s.f_shift) < 2.0 * s.f_shift_error;
          fails.push_back("F shift " + fmt(s.f_shift, 2) + " ± " + fmt(s.f_shift_error, 2) +
                          (within ? " (within its error: undecided at this ensemble size)" : ""));
        }
        if (s.miss_fraction() > kMaxSlipMissFraction) {
          fails.push_back("slips missed/mislocated " + percent(s.miss_fraction()));
        }
      }
      s.acceptable = fails.empty();
      for (std::size_t i = 0; i < fails.size(); ++i) s.why_not += (i ? "; " : "") + fails[i];
      summaries.push_back(std::move(s));
    }
  }

  // accuracy_summary.csv: what the Pareto plot draws.
  {
    std::ofstream csv(out / "accuracy_summary.csv");
    csv << "variant,d,p_tilde,N_max,runs,cpu_per_strain,wall_per_strain,evals_per_strain,"
           "speedup,median_max_dmu,median_rms_dmu,f_shift,acceptable,reference,baseline\n";
    for (const auto& s : summaries) {
      const auto& v = *std::find_if(variants.begin(), variants.end(),
                                    [&](const VariantInfo& x) { return x.name == s.variant; });
      char line[512];
      std::snprintf(line, sizeof line,
                    "%s,%d,%.9g,%d,%d,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%d,%d,%d\n",
                    s.variant.c_str(), s.d, s.p, s.n_max, s.n_runs, s.cpu, s.wall, s.evals,
                    s.speedup, s.max_dmu, s.rms_dmu, s.f_shift, s.acceptable ? 1 : 0,
                    v.reference ? 1 : 0, v.baseline ? 1 : 0);
      csv << line;
    }
  }

  std::ostringstream md;
  md << "# yieldscale accuracy report\n\n";
  md << "- built by yieldscale " << yieldscale::kProgramVersion << ", commit "
     << yieldscale::kGitRevision << "\n";
  const fs::path study_file = workspace / "study.toml";
  if (fs::exists(study_file)) {
    md << "- study file: `" << study_file.string() << "` (hash "
       << common::text_hash(read_text(study_file)) << ")\n";
  }
  md << "- reference: **" << reference.name << "** (" << reference.settings() << ")\n";
  if (base_it != variants.end()) {
    md << "- baseline: **" << base_it->name << "** (" << base_it->settings() << ")\n";
  }
  md << "- every variant shears the same prepared packings as the reference (the scene's "
        "prepare.* settings); errors are run-by-run differences from the reference run of the "
        "same packing (docs/accuracy.md)\n\n";

  Table settings{{"variant", "method", "force_tol", "pressure_tol", "d_gamma", "predictor"}, {}};
  for (const auto& v : variants) {
    settings.rows.push_back(
        {v.name + (v.reference ? " (reference)" : "") + (v.baseline ? " (baseline)" : ""), v.method,
         fmt(v.force_tol, 3), fmt(v.pressure_tol, 3), fmt(v.d_gamma, 3),
         v.extrapolate ? "yes" : "no"});
  }
  md << "## Settings\n\n" << markdown(settings) << "\n";
  emit(settings, out, "accuracy_settings", "Settings of the accuracy study");

  for (const auto& g : groups) {
    Table t{{"variant", "CPU s / strain (N_max)", "wall s / strain", "force evals / strain",
             "speed-up vs ref", "max |dmu| before 1st slip (median)", "rms |dmu| (median)",
             "worst max |dmu|", "slips followed", "located", "mislocated", "missed", "spurious",
             "slip count / ref", "shift of mu at F=1/2", "its error (bound)", "max |dF|", "mu_c",
             "acceptable"},
            {}};
    for (const auto& s : summaries) {
      if (s.d != g.first || s.p != g.second) continue;
      const bool is_ref = s.variant == reference.name;
      t.rows.push_back(
          {s.variant, fmt(s.cpu, 3), fmt(s.wall, 3), fmt(s.evals, 3), fmt(s.speedup, 3),
           is_ref ? "0" : fmt(s.max_dmu, 2), is_ref ? "0" : fmt(s.rms_dmu, 2),
           is_ref ? "0" : fmt(s.worst_dmu, 2), is_ref ? "-" : std::to_string(s.tracked),
           is_ref ? "-" : std::to_string(s.located), is_ref ? "-" : std::to_string(s.mislocated),
           is_ref ? "-" : std::to_string(s.missed), is_ref ? "-" : std::to_string(s.spurious),
           fmt(s.slip_ratio, 3), is_ref ? "0" : fmt(s.f_shift, 2),
           is_ref ? "-" : fmt(s.f_shift_error, 2), is_ref ? "0" : fmt(s.f_max_diff, 2),
           with_error(s.mu_c), is_ref ? "reference" : (s.acceptable ? "yes" : "no: " + s.why_not)});
    }
    char name[64];
    std::snprintf(name, sizeof name, "accuracy_d%d_p%g", g.first, g.second);
    md << "## d = " << g.first << ", p~ = " << fmt(g.second) << "\n\n"
       << "Cost at N_max = "
       << std::find_if(summaries.begin(), summaries.end(),
                       [&](const Summary& s) { return s.d == g.first && s.p == g.second; })
              ->n_max
       << " (median over seeds), on the machine the study ran on; errors over every size.\n\n"
       << markdown(t) << "\n";
    emit(t, out, name, "Accuracy against cost");

    // mu_c shift.
    const Estimate ref_mu_c = mu_c_of(reference.name, g);
    if (std::isfinite(ref_mu_c.value)) {
      md << "Fitted mu_c of the reference: " << with_error(ref_mu_c)
         << "; each variant's shift from it, with the error of the shift from the paired run "
            "bootstrap (both fits rest on the same packings, so the shift's error is not the "
            "two errors combined; docs/accuracy.md): ";
      bool first = true;
      const GroupFit* ref_group = group_fit(reference.name, g);
      for (const auto& s : summaries) {
        if (s.d != g.first || s.p != g.second || s.variant == reference.name) continue;
        md << (first ? "" : ", ") << s.variant << " ";
        first = false;
        const GroupFit* var_group = group_fit(s.variant, g);
        if (!std::isfinite(s.mu_c.value) || ref_group == nullptr || var_group == nullptr) {
          md << "no fit";
          continue;
        }
        const PairedShift shift = paired_shift(*ref_group, *var_group, "mu_c");
        if (std::isfinite(shift.error)) {
          md << with_error(Estimate{shift.shift, shift.error, kNaN, {}}) << " (" << shift.pairs
             << " pairs)";
        } else {
          md << fmt(shift.shift, 2) << " (no error: " << shift.why_not << ")";
        }
      }
      md << ".\n\n";
    } else {
      md << "No fitted mu_c for the reference at this (d, p~): the ensembles are too small or "
            "the fit did not converge (fit/" +
                reference.name + "/fit.md).\n\n";
    }

    // Single-setting effects against the baseline.
    if (base_it != variants.end()) {
      const auto find = [&](const std::string& n) {
        return std::find_if(summaries.begin(), summaries.end(), [&](const Summary& s) {
          return s.variant == n && s.d == g.first && s.p == g.second;
        });
      };
      const auto base = find(base_it->name);
      std::vector<std::string> lines;
      for (const auto& v : variants) {
        if (v.reference || v.baseline) continue;
        std::vector<std::string> changed;
        if (v.method != base_it->method) changed.push_back("method " + v.method);
        if (v.force_tol != base_it->force_tol) changed.push_back("force_tol " + fmt(v.force_tol));
        if (v.pressure_tol != base_it->pressure_tol) {
          changed.push_back("pressure_tol " + fmt(v.pressure_tol));
        }
        if (v.d_gamma != base_it->d_gamma) changed.push_back("d_gamma " + fmt(v.d_gamma));
        if (v.extrapolate != base_it->extrapolate) changed.push_back("predictor off");
        if (changed.size() != 1) continue;
        const auto s = find(v.name);
        if (s == summaries.end() || base == summaries.end()) continue;
        lines.push_back("- " + changed.front() + " (" + v.name + "): mu error " +
                        fmt(base->max_dmu, 2) + " -> " + fmt(s->max_dmu, 2) + ", F shift " +
                        fmt(base->f_shift, 2) + " -> " + fmt(s->f_shift, 2) +
                        ", slips missed or mislocated " + percent(base->miss_fraction()) + " -> " +
                        percent(s->miss_fraction()) + ", CPU per strain " + fmt(base->cpu, 3) +
                        " -> " + fmt(s->cpu, 3) + " s");
      }
      if (!lines.empty()) {
        md << "Where the error comes from: each line changes one setting of the baseline ("
           << base_it->name << ": mu error " << fmt(base->max_dmu, 2) << ", F shift "
           << fmt(base->f_shift, 2) << ").\n\n";
        for (const auto& l : lines) md << l << "\n";
        md << "\n";
      }
    }
  }

  // Recommendations per (d, p~).
  Table rec{{"d", "p~", "recommended", "settings", "CPU s / strain", "speed-up vs ref", "max |dmu|",
             "F shift"},
            {}};
  for (const auto& g : groups) {
    const Summary* best = nullptr;
    for (const auto& s : summaries) {
      if (s.d != g.first || s.p != g.second || s.variant == reference.name || !s.acceptable) {
        continue;
      }
      if (best == nullptr || s.cpu < best->cpu) best = &s;
    }
    if (best == nullptr) {
      rec.rows.push_back({std::to_string(g.first), fmt(g.second), "the reference",
                          "no cheaper setting met the criteria", "-", "-", "-", "-"});
      continue;
    }
    const auto& v = *std::find_if(variants.begin(), variants.end(),
                                  [&](const VariantInfo& x) { return x.name == best->variant; });
    rec.rows.push_back({std::to_string(g.first), fmt(g.second), best->variant, v.settings(),
                        fmt(best->cpu, 3), fmt(best->speedup, 3), fmt(best->max_dmu, 2),
                        fmt(best->f_shift, 2)});
  }
  md << "## Recommended settings\n\n"
     << "The cheapest setting (CPU time per unit strain) whose median max |mu - mu_ref| before "
        "the first slip is at most "
     << fmt(kMaxMuError) << ", whose shift of mu at F = 1/2 is at most " << fmt(kMaxFShift)
     << " and which misses or mislocates at most " << percent(kMaxSlipMissFraction)
     << " of the slips it follows.\n\n"
     << markdown(rec) << "\n";
  emit(rec, out, "accuracy_recommended", "Recommended settings");

  if (figures) {
    const fs::path script = fs::path(YS_SOURCE_DIR) / "reports" / "accuracy_figures.py";
    const std::string cmd = "/usr/bin/python3 '" + script.string() + "' --summary '" +
                            (out / "accuracy_summary.csv").string() + "' --out '" +
                            (out / "figures").string() + "' 2>&1";
    FILE* pipe = popen(cmd.c_str(), "r");
    std::string output;
    char buf[512];
    while (pipe && std::fgets(buf, sizeof buf, pipe)) output += buf;
    const int status = pipe ? pclose(pipe) : -1;
    if (status != 0) throw ReportError("figures failed (" + cmd + "):\n" + output);
    std::istringstream lines(output);
    std::string name;
    md << "## Pareto plot\n\n";
    while (std::getline(lines, name)) {
      if (name.size() > 4 && name.substr(name.size() - 4) == ".png") {
        result.figures.push_back(name);
        md << "![Error against cost](figures/" << name << ")\n\n";
      }
    }
    md << "Each point is one setting: the median max |mu - mu_ref| before the first slip "
          "against CPU seconds per unit strain at N_max (green: acceptable, square: the baseline, "
          "dotted line: the reference's cost); the line joins the settings no other beats on "
          "both.\n";
  }
  result.markdown = out / "report.md";
  std::ofstream(result.markdown) << md.str();
  return result;
}

}  // namespace reports
