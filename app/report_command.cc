// `yieldscale report`: the Markdown report (tables also as CSV and LaTeX) with figures, from
// tables and fit.json.
#include <boost/program_options.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "app/command.h"
#include "reports/accuracy_report.h"
#include "reports/report.h"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace app {

int report_command(const std::vector<std::string>& args) {
  std::string workspace;
  std::string out;
  std::string tables;
  std::string fit;
  std::string figdata;
  std::string study;
  po::options_description opts("options");
  opts.add_options()("help,h", "show this help")(
      "workspace", po::value<std::string>(&workspace),
      "a study workspace (positional): reads WORKSPACE/tables, WORKSPACE/fit/fit.json, "
      "WORKSPACE/figdata and WORKSPACE/study.toml")("out", po::value<std::string>(&out),
                                                    "output folder (default: WORKSPACE/report)")(
      "tables", po::value<std::string>(&tables), "tables folder (instead of a workspace)")(
      "fit", po::value<std::string>(&fit), "fit.json")("figdata", po::value<std::string>(&figdata),
                                                       "folder of traces.csv and snapshots.csv")(
      "study", po::value<std::string>(&study), "the study file (its hash is reported)")(
      "no-figures", "tables only");
  po::positional_options_description pos;
  pos.add("workspace", 1);
  po::variables_map vm;
  po::store(po::command_line_parser(args).options(opts).positional(pos).run(), vm);
  if (vm.count("help")) {
    std::cout << "usage: yieldscale report WORKSPACE [--out DIR]\n"
                 "       yieldscale report --tables DIR [--fit FILE] [--figdata DIR] "
                 "[--study FILE] --out DIR\n"
                 "Builds report.md with the critical parameters (and the paper's beside them),\n"
                 "the N_min comparison, the run counts behind every number and the figures of\n"
                 "the paper (PNG), plus the tables as CSV and LaTeX, from tables and fit.json.\n\n"
              << opts;
    return 0;
  }
  po::notify(vm);
  reports::ReportInputs in;
  if (!workspace.empty() && fs::exists(fs::path(workspace) / "accuracy" / "runs.csv")) {
    // An accuracy study's workspace (data/studies/accuracy.toml): its own report.
    const fs::path w = workspace;
    const auto result = reports::build_accuracy_report(
        w, out.empty() ? w / "report" : fs::path(out), vm.count("no-figures") == 0);
    for (const auto& note : result.warnings) std::fprintf(stderr, "note: %s\n", note.c_str());
    std::printf("%s\n", result.markdown.c_str());
    return 0;
  }
  if (!workspace.empty()) {
    const fs::path w = workspace;
    in.tables = tables.empty() ? w / "tables" : fs::path(tables);
    in.fit_json = fit.empty() ? w / "fit" / "fit.json" : fs::path(fit);
    in.figure_data = figdata.empty() ? w / "figdata" : fs::path(figdata);
    in.study_file = study.empty() ? w / "study.toml" : fs::path(study);
    if (out.empty()) out = (w / "report").string();
  } else {
    if (tables.empty()) throw UsageError("give a workspace or --tables (see --help)");
    if (out.empty()) throw UsageError("--out is required without a workspace");
    in.tables = tables;
    in.fit_json = fit;
    in.figure_data = figdata;
    in.study_file = study;
  }
  if (!fs::exists(in.tables)) throw UsageError(in.tables.string() + ": no such tables folder");
  in.figures = vm.count("no-figures") == 0;
  const auto result = reports::build_report(in, out);
  for (const auto& w : result.warnings) std::fprintf(stderr, "note: %s\n", w.c_str());
  std::printf("%s\n", result.markdown.c_str());
  return 0;
}

}  // namespace app
