#include "fits/cli.h"

#include <glog/logging.h>

#include <algorithm>
#include <boost/program_options.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "fits/fit_output.h"
#include "fits/fit_study.h"
#include "fits/run_layer.h"
#include "fits/table.h"
#include "yieldscale/version.h"

namespace fits {
namespace {

namespace po = boost::program_options;

constexpr const char* kUsage =
    "usage: yieldscale fit TABLES_DIR --out DIR [options]\n"
    "\n"
    "Fits the finite-size scaling forms of Thompson and Clark, Eqs. (2)-(4), to the tables of\n"
    "`yieldscale analyze` in TABLES_DIR (F.csv, gamma_slip.csv, gamma_ms.csv: any subset; the\n"
    "per-run layer per_run.h5 if present), separately for every (d, p~) in them:\n"
    "  F            = f((mu - mu_c) L^(1/nu))                      f = erfc(cubic)/2\n"
    "  <gamma_slip> = L^(beta/nu) G((mu - mu_c) L^(1/nu))          G = exp(cubic)\n"
    "  <gamma_ms>   = L^(beta_ms/nu_ms) G_ms((mu - mu_c) L^(1/nu_ms))\n"
    "with optional corrections to scaling L^(-omega) (shift and width of x, amplitude).\n"
    "The joint fit shares mu_c (all), nu (F, gamma_slip) and omega; each observable is also\n"
    "fitted alone. Every fit is repeated for each N_min of a sweep, with and without\n"
    "corrections; N_min is chosen as the smallest value beyond which the fits agree within\n"
    "errors. Starting values are found from the data (F crossings and widths, scans), then a\n"
    "multistart. Errors: bootstrap over runs (per_run.h5), or a parametric bootstrap from the\n"
    "table errors, and the covariance scaled by chi2/dof beside it.\n"
    "Writes DIR/fit.json and DIR/fit.md. Every fit has a status: converged, at_bound (a\n"
    "parameter on its bound), poor (chi2/dof too large, non-monotone f) or failed (with the\n"
    "reason). Details: docs/fits.md.\n"
    "\n"
    "exit codes: 0 ok (statuses are results), 1 runtime failure, 2 bad input\n"
    "\n"
    "options";

// "32,64,128", also written as a TOML array "[32, 64, 128]" (study files pass those).
template <typename T>
std::vector<T> parse_list(std::string text, const char* option) {
  std::erase_if(text, [](char c) { return c == '[' || c == ']' || c == ' ' || c == '"'; });
  std::vector<T> values;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    if (item.empty()) continue;
    std::istringstream in(item);
    T value{};
    in >> value;
    if (!in || !in.eof()) {
      throw po::error(std::string("--") + option + ": '" + item + "' is not a number");
    }
    values.push_back(value);
  }
  return values;
}

std::pair<double, double> parse_range(const std::string& text, const char* option) {
  const std::vector<double> v = parse_list<double>(text, option);
  if (v.size() != 2 || !(v[0] < v[1])) {
    throw po::error(std::string("--") + option + " needs LOW,HIGH with LOW < HIGH, not '" + text +
                    "'");
  }
  return {v[0], v[1]};
}

std::string file_hash(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::uint64_t h = 0xcbf29ce484222325ULL;
  char buffer[1 << 16];
  while (in) {
    in.read(buffer, sizeof buffer);
    for (std::streamsize i = 0; i < in.gcount(); ++i) {
      h ^= static_cast<unsigned char>(buffer[i]);
      h *= 0x100000001b3ULL;
    }
  }
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(h));
  return text;
}

void write_atomically(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::path temporary = path;
  temporary += ".partial";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw std::runtime_error(temporary.string() + ": cannot write");
  }
  std::filesystem::rename(temporary, path);
}

struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Ceres reports through glog, e.g. a rank-deficient covariance as an ERROR line; the fitter
// turns those conditions into fit statuses, so the lines are noise on the terminal. Raises
// glog's threshold while alive (restored after), unless --verbose.
class QuietSolverLog {
 public:
  explicit QuietSolverLog(bool quiet) : previous_(FLAGS_minloglevel) {
    if (quiet) FLAGS_minloglevel = google::GLOG_FATAL;
  }
  ~QuietSolverLog() { FLAGS_minloglevel = previous_; }
  QuietSolverLog(const QuietSolverLog&) = delete;
  QuietSolverLog& operator=(const QuietSolverLog&) = delete;

 private:
  int previous_;
};

}  // namespace

int run_fit_command(int argc, char** argv) {
  std::string tables_dir;
  std::string out_dir;
  std::string observables = "all";
  std::string n_min_text;
  std::string window_sweep_text = "2,4";
  std::string corrections = "both";
  std::string omega_bounds = "0.1,5";
  std::string nu_bounds = "0.2,10";
  std::string beta_bounds = "-10,10";
  std::string bootstrap_method = "auto";
  std::string d_filter;
  std::string p_filter;
  double omega = 0.0;
  int f_degree = 3;
  int gamma_degree = 3;
  StudyOptions options;
  bool no_separate = false;
  bool quiet = false;
  bool verbose = false;

  po::options_description visible(kUsage);
  visible.add_options()("help,h", "print this help")(
      "out,o", po::value(&out_dir), "output directory for fit.json and fit.md (created)")(
      "observables", po::value(&observables)->default_value(observables),
      "observables of the joint fit: 'all' (those with a table) or a list of F, gamma_slip, "
      "gamma_ms, e.g. F,gamma_slip")(
      "no-separate", po::bool_switch(&no_separate),
      "skip the fits of each observable alone (by default reported next to the joint fit)")(
      "n-min", po::value(&n_min_text),
      "N_min values of the sweep, e.g. 32,64,128 (default: every size that leaves at least "
      "--min-sizes sizes)")("min-sizes",
                            po::value(&options.min_sizes)->default_value(options.min_sizes),
                            "automatic N_min sweep: sizes left at the largest N_min")(
      "x-window", po::value(&options.x_window)->default_value(options.x_window),
      "fit rows with |x| <= X, x in units of the F transition width at the reference size")(
      "window-sweep", po::value(&window_sweep_text)->default_value(window_sweep_text),
      "further |x| windows at the chosen N_min (joint fit), for the systematic error; "
      "'none' for no sweep")(
      "corrections", po::value(&corrections)->default_value(corrections),
      "corrections to scaling: none, with, or both (each fit with and without)")(
      "omega", po::value(&omega),
      "fix the correction exponent omega at this value (default: fitted within --omega-bounds)")(
      "omega-bounds", po::value(&omega_bounds)->default_value(omega_bounds),
      "LOW,HIGH bounds of a fitted omega (LOW > 0)")(
      "nu-bounds", po::value(&nu_bounds)->default_value(nu_bounds),
      "LOW,HIGH bounds of nu and nu_ms")("beta-bounds",
                                         po::value(&beta_bounds)->default_value(beta_bounds),
                                         "LOW,HIGH bounds of beta/nu and beta_ms/nu_ms")(
      "f-degree", po::value(&f_degree)->default_value(f_degree),
      "degree of the polynomial P in F = erfc(P(x))/2 (0..5)")(
      "gamma-degree", po::value(&gamma_degree)->default_value(gamma_degree),
      "degree of the polynomial Q in <gamma> = L^(beta/nu) exp(Q(x)) (0..5)")(
      "starts", po::value(&options.fit.n_starts)->default_value(options.fit.n_starts),
      "multistart: number of starting points per fit (the automatic start and quasi-random "
      "points around it)")(
      "max-chi2-per-dof",
      po::value(&options.fit.max_chi2_per_dof)->default_value(options.fit.max_chi2_per_dof),
      "status poor above this chi2/dof")(
      "max-iterations",
      po::value(&options.fit.max_iterations)->default_value(options.fit.max_iterations),
      "Levenberg-Marquardt iterations per solve")(
      "bootstrap", po::value(&options.bootstrap)->default_value(options.bootstrap),
      "bootstrap resamples (0: covariance errors only)")(
      "bootstrap-method", po::value(&bootstrap_method)->default_value(bootstrap_method),
      "auto (runs if per_run.h5 matches the tables, else parametric), runs, parametric, none")(
      "seed", po::value(&options.seed)->default_value(options.seed), "bootstrap seed")(
      "agreement-sigma",
      po::value(&options.agreement_sigma)->default_value(options.agreement_sigma),
      "N_min rule: fits agree when every parameter differs by at most this many combined "
      "errors")("min-runs", po::value(&options.data.min_runs)->default_value(options.data.min_runs),
                "rows from fewer runs are not fitted (their standard error is too uncertain)")(
      "max-censored-fraction",
      po::value(&options.data.max_censored_fraction)
          ->default_value(options.data.max_censored_fraction),
      "gamma_ms rows with a larger fraction of runs that never reached mu are not fitted")(
      "d", po::value(&d_filter), "fit only these dimensions, e.g. 2 or 2,3")(
      "p-tilde", po::value(&p_filter), "fit only these p~ values, e.g. 0.05,0.001")(
      "quiet,q", po::bool_switch(&quiet), "no progress on stderr")(
      "verbose", po::bool_switch(&verbose), "also show the solver library's log messages");
  po::options_description hidden;
  hidden.add_options()("tables", po::value(&tables_dir));
  po::options_description all;
  all.add(visible).add(hidden);
  po::positional_options_description positional;
  positional.add("tables", 1);

  try {
    po::variables_map vm;
    po::store(po::command_line_parser(argc, argv).options(all).positional(positional).run(), vm);
    if (vm.count("help")) {
      std::cout << visible << "\n";
      return 0;
    }
    po::notify(vm);
    if (tables_dir.empty()) throw BadInput("missing TABLES_DIR (see yieldscale fit --help)");
    if (out_dir.empty()) throw BadInput("missing --out DIR (see yieldscale fit --help)");

    // Resolve and validate the options.
    if (observables != "all") {
      options.observables.fill(false);
      std::stringstream stream(observables);
      std::string item;
      while (std::getline(stream, item, ',')) {
        const std::optional<Observable> o = parse_observable(item);
        if (!o) {
          throw BadInput("--observables: unknown observable '" + item +
                         "' (F, gamma_slip or gamma_ms)");
        }
        options.observables[static_cast<std::size_t>(index_of(*o))] = true;
      }
    }
    options.separate = !no_separate;
    if (!n_min_text.empty()) options.n_min = parse_list<std::int64_t>(n_min_text, "n-min");
    for (const std::int64_t n : options.n_min) {
      if (n < 1) throw BadInput("--n-min: values must be positive");
    }
    if (options.min_sizes < 2) throw BadInput("--min-sizes must be at least 2");
    if (!(options.x_window > 0.0)) throw BadInput("--x-window must be positive");
    if (window_sweep_text == "none") {
      options.window_sweep.clear();
    } else {
      options.window_sweep = parse_list<double>(window_sweep_text, "window-sweep");
      for (const double w : options.window_sweep) {
        if (!(w > 0.0)) throw BadInput("--window-sweep: windows must be positive");
      }
    }
    if (corrections == "none") {
      options.with_corrections = false;
    } else if (corrections == "with") {
      options.without_corrections = false;
    } else if (corrections != "both") {
      throw BadInput("--corrections must be none, with or both, not '" + corrections + "'");
    }
    const auto [omega_low, omega_high] = parse_range(omega_bounds, "omega-bounds");
    if (!(omega_low > 0.0)) throw BadInput("--omega-bounds: omega must be bounded above 0");
    options.fit.bounds.omega_min = omega_low;
    options.fit.bounds.omega_max = omega_high;
    std::tie(options.fit.bounds.nu_min, options.fit.bounds.nu_max) =
        parse_range(nu_bounds, "nu-bounds");
    if (!(options.fit.bounds.nu_min > 0.0))
      throw BadInput("--nu-bounds: nu must be bounded above 0");
    std::tie(options.fit.bounds.beta_over_nu_min, options.fit.bounds.beta_over_nu_max) =
        parse_range(beta_bounds, "beta-bounds");
    if (vm.count("omega")) {
      if (!(omega > 0.0)) throw BadInput("--omega must be positive");
      options.fix_omega = true;
      options.fit.omega_fixed = omega;
    }
    if (f_degree < 0 || f_degree >= kMaxShapeTerms) throw BadInput("--f-degree must be 0 to 5");
    if (gamma_degree < 0 || gamma_degree >= kMaxShapeTerms) {
      throw BadInput("--gamma-degree must be 0 to 5");
    }
    if (f_degree == 0) throw BadInput("--f-degree 0 has no dependence on x; use 1 to 5");
    options.fit.f_terms = f_degree + 1;
    options.fit.strain_terms = gamma_degree + 1;
    if (options.fit.n_starts < 1) throw BadInput("--starts must be at least 1");
    if (!(options.fit.max_chi2_per_dof > 0.0))
      throw BadInput("--max-chi2-per-dof must be positive");
    if (options.fit.max_iterations < 1) throw BadInput("--max-iterations must be at least 1");
    if (options.bootstrap < 0) throw BadInput("--bootstrap must be 0 or more");
    if (bootstrap_method == "auto") {
      options.bootstrap_choice = BootstrapChoice::kAuto;
    } else if (bootstrap_method == "runs") {
      options.bootstrap_choice = BootstrapChoice::kRuns;
    } else if (bootstrap_method == "parametric") {
      options.bootstrap_choice = BootstrapChoice::kParametric;
    } else if (bootstrap_method == "none") {
      options.bootstrap_choice = BootstrapChoice::kNone;
    } else {
      throw BadInput("--bootstrap-method must be auto, runs, parametric or none, not '" +
                     bootstrap_method + "'");
    }
    if (!(options.agreement_sigma > 0.0)) throw BadInput("--agreement-sigma must be positive");
    if (options.data.min_runs < 2) throw BadInput("--min-runs must be at least 2");
    if (!(options.data.max_censored_fraction >= 0.0 && options.data.max_censored_fraction <= 1.0)) {
      throw BadInput("--max-censored-fraction must lie in [0, 1]");
    }
    const std::vector<int> d_values =
        d_filter.empty() ? std::vector<int>{} : parse_list<int>(d_filter, "d");
    const std::vector<double> p_values =
        p_filter.empty() ? std::vector<double>{} : parse_list<double>(p_filter, "p-tilde");

    // Inputs.
    const TableSet tables = read_table_dir(tables_dir);
    const std::filesystem::path layer_path = std::filesystem::path(tables_dir) / "per_run.h5";
    std::optional<RunLayer> layer;
    std::string layer_hash;
    const bool wants_layer =
        options.bootstrap > 0 && (options.bootstrap_choice == BootstrapChoice::kAuto ||
                                  options.bootstrap_choice == BootstrapChoice::kRuns);
    if (std::filesystem::exists(layer_path)) {
      layer_hash = file_hash(layer_path);
      if (wants_layer) {
        try {
          layer = read_run_layer(layer_path);
        } catch (const std::exception& e) {
          if (options.bootstrap_choice == BootstrapChoice::kRuns) {
            throw BadInput(std::string("--bootstrap-method runs: ") + e.what());
          }
          std::fprintf(stderr, "warning: %s; using the parametric bootstrap\n", e.what());
        }
      }
    } else if (options.bootstrap_choice == BootstrapChoice::kRuns && options.bootstrap > 0) {
      throw BadInput("--bootstrap-method runs needs " + layer_path.string());
    }
    std::vector<Group> groups;
    for (Group& g : group_tables(tables)) {
      const bool d_ok = d_values.empty() ||
                        std::find(d_values.begin(), d_values.end(), g.key.d) != d_values.end();
      bool p_ok = p_values.empty();
      for (const double p : p_values)
        p_ok = p_ok || std::fabs(p - g.key.p_tilde) <= 1e-12 * std::fabs(p);
      if (d_ok && p_ok) groups.push_back(std::move(g));
    }
    if (groups.empty()) throw BadInput("no (d, p_tilde) group in the tables matches --d/--p-tilde");
    bool any_fittable = false;
    for (const Group& g : groups) any_fittable = any_fittable || g.sizes().size() >= 2;
    if (!any_fittable) {
      throw BadInput(std::string("every (d, p_tilde) group has a single system size (N=") +
                     std::to_string(groups.front().sizes().front()) +
                     "): a finite-size scaling fit needs at least two");
    }

    // Fits.
    const QuietSolverLog quiet_solver(!verbose);
    std::vector<GroupResult> results;
    for (const Group& g : groups) {
      const auto start = std::chrono::steady_clock::now();
      if (!quiet) {
        std::fprintf(stderr, "fitting d=%d p_tilde=%g (%zu sizes) ...\n", g.key.d, g.key.p_tilde,
                     g.sizes().size());
      }
      results.push_back(fit_group(g, layer ? &*layer : nullptr, options));
      if (!quiet) {
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::fprintf(stderr, "  %zu fits, %s, %.1f s\n", results.back().fits.size(),
                     bootstrap_method_name(results.back().bootstrap_method), seconds);
      }
    }

    // Output.
    OutputContext context;
    context.program_version = yieldscale::kProgramVersion;
    context.git_revision = yieldscale::kGitRevision;
    context.tables_dir = tables_dir;
    for (const auto& t : tables.tables) {
      if (t) context.tables.push_back(&*t);
    }
    context.per_run_layer_present = std::filesystem::exists(layer_path);
    context.per_run_layer_hash = layer_hash;
    context.options = &options;
    std::filesystem::create_directories(out_dir);
    write_atomically(std::filesystem::path(out_dir) / "fit.json", fit_json(results, context));
    write_atomically(std::filesystem::path(out_dir) / "fit.md", fit_markdown(results, context));

    for (const GroupResult& r : results) {
      std::printf("d=%d p_tilde=%g: ", r.key.d, r.key.p_tilde);
      if (r.refused) {
        std::printf("refused: %s\n", r.refusal.c_str());
        continue;
      }
      if (r.headline < 0) {
        std::printf("no result: %s\n", r.headline_why.c_str());
        continue;
      }
      const Selection& s = r.selections[static_cast<std::size_t>(r.headline)];
      const FitResult& f = r.fits[static_cast<std::size_t>(s.fit)];
      std::printf("%s, corrections %s, N_min=%lld:", s.observables.c_str(),
                  corrections_name(s.corrections), static_cast<long long>(s.n_min));
      for (const Parameter p : kAllParameters) {
        if (!f[p].fitted) continue;
        std::printf(" %s=%s", parameter_name(p), format_with_error(f[p].value, f[p].error).c_str());
      }
      std::printf("\n");
    }
    std::printf("wrote %s/fit.json and %s/fit.md\n", out_dir.c_str(), out_dir.c_str());
    return 0;
  } catch (const po::error& e) {
    std::fprintf(stderr, "error: %s (see yieldscale fit --help)\n", e.what());
    return 2;
  } catch (const BadInput& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const TableError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}

}  // namespace fits
