// AnalysisSettings: what `yieldscale analyze` measures, from a study file's [analysis] table and
// --set overrides.
//
// Keys (all under [analysis]; defaults in brackets):
//   gamma_cut             start of the slip regime: states with gamma > gamma_cut [0.5]
//   mu_min, mu_max, mu_step   the mu grid as a range [0, 0.2, 0.001: 201 points]
//   mu_list               the mu grid as an explicit, strictly increasing list (instead of a range)
//   slip_threshold        a slip is a drop of mu by more than this between consecutive states;
//                         "auto" = kSlipThresholdPerForceTol * the run's relax.force_tol ["auto"]
//   count_adjacent        gamma_slip counts successive states one step apart [false]
//   allow_mixed           analyse runs whose non-swept settings differ together [false]
//   include_incomplete    analyse the flushed prefix of runs without `complete` [false]
//   slip_hist_min, slip_hist_max, slip_bins_per_decade   stress-drop histogram [1e-6, 1, 10]
//   contacts_gamma_bin    strain bin of the Delta Z / Z_iso profile [0.01]
// Unknown keys, wrong types and invalid values throw SettingsError naming the key.
//
// Not here: reading runs, or any CLI parsing beyond the text of one --set.
#pragma once

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/mu_grid.h"
#include "pipeline/slip_detector.h"

namespace pipeline {

// The auto slip threshold in units of the relaxation's force tolerance: consecutive states of an
// elastic branch differ in mu by about the force tolerance (relative to p D^(d-1)); ten times it
// is safely above that noise and far below the smallest resolved slips (docs/pipeline.md).
inline constexpr double kSlipThresholdPerForceTol = 10.0;
// The force tolerance assumed for a run file that does not carry relax.force_tol (the scene
// default).
inline constexpr double kDefaultForceTol = 1e-6;

class SettingsError : public std::runtime_error {
 public:
  SettingsError(std::string key, const std::string& message)
      : std::runtime_error(message), key_(std::move(key)) {}
  // The dotted key at fault ("analysis.mu_step"), empty for a file that cannot be read.
  const std::string& key() const { return key_; }

 private:
  std::string key_;
};

struct AnalysisSettings {
  double gamma_cut = 0.5;
  // The grid, and how it was given (for provenance): a range or an explicit list.
  MuGrid mu_grid;
  bool mu_from_list = false;
  double mu_min = 0.0;
  double mu_max = 0.2;
  double mu_step = 0.001;
  std::optional<double> slip_threshold;  // empty: auto
  bool count_adjacent = false;
  bool allow_mixed = false;
  bool include_incomplete = false;
  SlipHistogramSpec slip_histogram;
  double contacts_gamma_bin = 0.01;

  // The slip threshold for a run with relaxation force tolerance `force_tol` (empty when the run
  // file does not say).
  double slip_threshold_for(std::optional<double> force_tol) const;
};

// Parses the [analysis] table of a study (other tables are ignored: they belong to other
// stages), then applies each override "analysis.key=value" (the "analysis." may be left out) in
// order. Values are TOML values; slip_threshold also takes the bare word auto, and mu_list a bare
// comma-separated list. An override of mu_list replaces a range from the study and vice versa.
AnalysisSettings parse_analysis_settings(std::string_view study_toml,
                                         const std::vector<std::string>& overrides,
                                         std::string_view source_name = "<study>");
// As above with the study read from a file (none: defaults plus overrides).
AnalysisSettings load_analysis_settings(const std::optional<std::filesystem::path>& study,
                                        const std::vector<std::string>& overrides);

// The settings as a JSON object (every key, resolved), for provenance.
std::string to_json(const AnalysisSettings& settings);
// Canonical text of the settings that change a run's measurements (not allow_mixed or
// include_incomplete): equal fingerprints give equal per-run results.
std::string fingerprint(const AnalysisSettings& settings);

}  // namespace pipeline
