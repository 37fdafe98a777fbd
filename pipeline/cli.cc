#include "pipeline/cli.h"

#include <unistd.h>

#include <boost/program_options.hpp>
#include <chrono>
#include <cstdio>
#include <exception>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "common/format.h"
#include "common/json_writer.h"
#include "pipeline/analysis_settings.h"
#include "pipeline/archive.h"

namespace pipeline {
namespace {

namespace po = boost::program_options;

constexpr const char* kUsage =
    "usage: yieldscale analyze RUNS... --out DIR [--study FILE] [--set key=value ...]\n"
    "                          [--jobs N] [--strict] [--no-cache] [--quiet]\n"
    "\n"
    "Analyses run files (files, folders searched recursively for *.h5, or quoted glob\n"
    "patterns) and writes per ensemble (d, N, p~) the tables F.csv, gamma_slip.csv,\n"
    "gamma_ms.csv, slips.csv, slip_sizes.csv, contacts.csv and contacts_gamma.csv (when\n"
    "contacts are recorded), the per-run layer per_run.h5 and the provenance tables.json\n"
    "into DIR. Per-run results are cached in DIR/cache by file identity, so re-analysing a\n"
    "grown archive reads only the new runs. Formats: docs/pipeline.md.\n"
    "\n"
    "analysis settings ([analysis] in the study file, or --set analysis.<key>=<value>):\n"
    "  gamma_cut=0.5            slip regime: states with gamma > gamma_cut\n"
    "  mu_min=0 mu_max=0.2 mu_step=0.001   the mu grid as a range (201 points)\n"
    "  mu_list=[0.05,0.06,...]  the mu grid as an explicit list instead\n"
    "  slip_threshold=auto      slip: a drop of mu larger than this between consecutive\n"
    "                           states; auto = 10 x the run's relax.force_tol\n"
    "  count_adjacent=false     gamma_slip also counts successive states one step apart\n"
    "  allow_mixed=false        pool runs whose non-swept settings (d_gamma, ...) differ\n"
    "  include_incomplete=false analyse the flushed prefix of runs still being written\n"
    "  slip_hist_min=1e-6 slip_hist_max=1 slip_bins_per_decade=10   stress-drop histogram\n"
    "  contacts_gamma_bin=0.01  strain bin of the Delta Z / Z_iso profile\n"
    "\n"
    "exit codes: 0 ok, 1 runtime failure, 2 bad input\n";

std::string join_command(int argc, char** argv) {
  std::string text = "yieldscale";
  for (int i = 0; i < argc; ++i) {
    text += ' ';
    text += argv[i];
  }
  return text;
}

std::string settings_line(const AnalysisSettings& s) {
  std::string line = "settings: gamma_cut=" + common::round_trip(s.gamma_cut) + " mu=";
  if (s.mu_from_list) {
    line += "list";
  } else {
    line += common::round_trip(s.mu_min) + ":" + common::round_trip(s.mu_step) + ":" +
            common::round_trip(s.mu_max);
  }
  line += " (" + std::to_string(s.mu_grid.size()) + " points) slip_threshold=" +
          (s.slip_threshold ? common::round_trip(*s.slip_threshold) : std::string("auto")) +
          " count_adjacent=" + (s.count_adjacent ? "true" : "false") +
          " allow_mixed=" + (s.allow_mixed ? "true" : "false") +
          " include_incomplete=" + (s.include_incomplete ? "true" : "false");
  return line;
}

}  // namespace

int run_analyze_command(int argc, char** argv) {
  std::vector<std::string> runs;
  std::string out_dir;
  std::string study;
  std::vector<std::string> overrides;
  unsigned jobs = 0;
  po::options_description options("options");
  options.add_options()("help,h", "show this help")("out,o", po::value<std::string>(&out_dir),
                                                    "output folder (created if missing); required")(
      "study", po::value<std::string>(&study),
      "study file (TOML) whose [analysis] table holds the settings")(
      "set", po::value<std::vector<std::string>>(&overrides)->composing(),
      "override one analysis setting: analysis.<key>=<value> (repeatable)")(
      "jobs,j", po::value<unsigned>(&jobs)->default_value(0),
      "parallel worker processes over files; 0 = one per hardware thread, 1 = none")(
      "strict", "fail with exit code 2, writing nothing, if any input cannot be analysed")(
      "no-cache", "ignore and do not write the per-run cache in DIR/cache")(
      "quiet,q", "no progress and no summary (errors still go to stderr)");
  po::options_description hidden;
  hidden.add_options()("runs", po::value<std::vector<std::string>>(&runs), "run files");
  po::options_description all;
  all.add(options).add(hidden);
  po::positional_options_description positional;
  positional.add("runs", -1);

  try {
    po::variables_map vm;
    po::store(po::command_line_parser(argc, argv).options(all).positional(positional).run(), vm);
    if (vm.count("help") > 0) {
      std::cout << kUsage << "\n" << options << "\n";
      return 0;
    }
    po::notify(vm);
    if (out_dir.empty()) throw po::error("--out DIR is required");
    if (runs.empty()) throw po::error("no run files given (RUNS...: files, folders or globs)");

    AnalyzeRequest request;
    request.inputs = runs;
    request.out_dir = out_dir;
    request.settings = load_analysis_settings(
        study.empty() ? std::nullopt : std::optional<std::filesystem::path>(study), overrides);
    request.settings_source = study.empty() ? "defaults" : study;
    request.overrides = overrides;
    request.jobs = jobs;
    request.strict = vm.count("strict") > 0;
    request.use_cache = vm.count("no-cache") == 0;
    request.command_line = join_command(argc, argv);
    const bool quiet = vm.count("quiet") > 0;
    if (!quiet && ::isatty(STDERR_FILENO) == 1) {
      const auto started = std::chrono::steady_clock::now();
      request.progress = [started](std::size_t done, std::size_t total, std::int64_t states) {
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
        const double eta =
            done > 0 ? seconds * static_cast<double>(total - done) / static_cast<double>(done)
                     : 0.0;
        std::fprintf(stderr, "\ranalyze: %zu/%zu runs, %.3g states/s, ETA %.0f s   ", done, total,
                     static_cast<double>(states) / std::max(seconds, 1e-9), eta);
        if (done == total) std::fputc('\n', stderr);
      };
    }

    const AnalyzeReport report = analyze(request);
    if (!quiet) {
      std::cout << settings_line(request.settings) << "\n" << format_summary(report, request);
      std::cout.flush();
    } else if (report.exit_code != 0) {
      std::cerr << "error: " << report.failure << "\n";
    }
    return report.exit_code;
  } catch (const po::error& e) {
    std::cerr << "error: " << e.what() << " (see yieldscale analyze --help)\n";
    return 2;
  } catch (const SettingsError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace pipeline
