// RunInfo and RunResult: what is known about one run file and what was measured on it.
//
// RunInfo comes from the run file's /parameters (sim/io/trajectory_schema.h): identity (run id,
// seed), the ensemble key (d, N, p~) and every other scalar scene setting as text, which is how
// runs are checked for settings that differ although they are not swept. RunResult adds the
// measurements; it is what the per-run cache stores and what the ensemble averages.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <string>

#include "pipeline/run_analysis.h"

namespace pipeline {

// The ensemble a run belongs to: one row group of every table.
struct EnsembleKey {
  int dimension = 0;
  int N = 0;
  double p_tilde = 0.0;

  auto operator<=>(const EnsembleKey&) const = default;
};

struct RunInfo {
  std::string path;
  std::string run_id;
  std::uint64_t seed = 0;
  EnsembleKey key;
  std::int64_t schema_version = 0;
  std::string program_version;
  std::string git_revision;
  bool complete = false;
  double d_gamma = std::numeric_limits<double>::quiet_NaN();    // NaN if not recorded
  double gamma_max = std::numeric_limits<double>::quiet_NaN();  // NaN if not recorded
  double force_tol = std::numeric_limits<double>::quiet_NaN();  // relax.force_tol, NaN if absent
  // Every other scalar /parameters attribute, as text, by its dotted scene key (d_gamma,
  // relax.method, ...): the settings that must agree across the runs of an analysis.
  std::map<std::string, std::string> settings;
  // What the run records.
  bool has_energy = false;
  bool has_contacts = false;
  bool has_contact_changes = false;
  // States the file holds (the flushed prefix for an incomplete run).
  std::int64_t n_states = 0;
  // The slip threshold the run was analysed with.
  double slip_threshold = std::numeric_limits<double>::quiet_NaN();
};

struct RunResult {
  RunInfo info;
  RunMeasures measures;
};

// Settings keys that do not have to agree across the runs of an analysis: the swept ensemble
// keys, the seed, output and bookkeeping settings (they change what is written, not the physics).
bool is_unchecked_setting(std::string_view key);

}  // namespace pipeline
