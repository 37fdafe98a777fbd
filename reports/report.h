// The report stage: a Markdown report (with the same tables as CSV and LaTeX) and its figures,
// built from the pipeline's tables and the fitter's fit.json only, never from raw runs.
//
// Every report names the commit it was built by, the hash of the study file, and the run
// counts behind each number; the paper's values stand beside ours where the paper gives them.
// Figures are drawn by reports/figures.py (matplotlib, Debian's python3) from the tables, the
// study's figure data (single-run traces, packings) and params.json, the fitted parameters
// this stage extracts from fit.json.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace reports {

struct ReportInputs {
  std::filesystem::path tables;       // F.csv, gamma_slip.csv, ..., tables.json
  std::filesystem::path fit_json;     // may be absent: the report says so
  std::filesystem::path figure_data;  // traces.csv, snapshots.csv; may be absent
  std::filesystem::path study_file;   // may be empty
  std::string title = "yieldscale report";
  bool figures = true;
};

struct ReportResult {
  std::filesystem::path markdown;
  std::vector<std::string> figures;   // file names under out/figures
  std::vector<std::string> warnings;  // what could not be drawn or found
};

class ReportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Writes out/report.md, out/tables/*.csv|*.tex, out/figures/*.png, out/params.json.
ReportResult build_report(const ReportInputs& in, const std::filesystem::path& out);

}  // namespace reports
